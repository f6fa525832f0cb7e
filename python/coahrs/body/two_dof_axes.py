"""Functional calibration of a 2-DoF joint: its two axes in the sensors' axes from the gyroscopes
and the sensors' orientations during free movement.

Method: Laidig D., Weygers I., Seel T. (2022), "Self-calibrating magnetometer-free inertial motion
tracking of 2-DoF joints", Sensors 22(24):9850. A 2-DoF joint (elbow flexion + pronation, a
universal joint, an ankle) turns the child relative to the parent first about an axis ``j1``
fixed in the parent, then about ``j2`` fixed in the child: ``R_rel = Rot(j1, α) Rot(j2, β)``. Two
constraints follow, for the axes in the earth frame ``a1 = R1 j1`` and ``a2 = R_δ R2 j2`` (``R1``,
``R2`` the sensors' orientations, ``R_δ`` a rotation by the heading offset ``δ`` about the vertical,
unknown when the orientations are estimated without magnetometers, each in an earth frame of its
own):

- **orientation**: the angle between the two axes does not change, since
  ``a1 · a2 = j1ᵀ Rot(j1, α) Rot(j2, β) j2 = j1 · j2``: ``e_ori = ∠(a1, a2) − γ = 0`` (``γ`` the
  fixed angle between the axes, estimated with them). Written as an angle rather than a cosine:
  a cosine is flat next to parallel axes, where a pair of nearly parallel vectors would fit
  trivially;
- **angular rate**: the relative angular rate ``ω_rel = R_δ R2 ω2 − R1 ω1 = α̇ a1 + β̇ a2`` lies in
  the plane of the two axes, ``e_ω = ω_rel · n = 0`` with ``n`` the plane's unit normal
  ``a1 × a2 / ‖a1 × a2‖`` (divided here by the RMS of the two sensors' rates, so that both
  residuals are without unit).

``j1``, ``j2``, ``δ`` and ``γ`` minimise the sum of both squared (Levenberg–Marquardt from a grid of
starting points, the axes moved on their tangent planes, Huber weights). Each axis' sign is not
observable (``(−j1, j2, 180° − γ)`` fits as well); it is fixed by a hint or by making the axis'
largest component positive.

The movement must turn the joint about **both** axes, independently (not one angle in lockstep
with the other) and widely: the second axis is only seen through the angle about it, and errors of
the orientation estimates (about 1° for ``coahrs.estimate``) tilt the axes along directions the
movement leaves weakly determined. Two figures say whether that happened: ``excitation`` (below
``min_excitation`` = 0.04 a direction is hardly determined at all: the simulator's reaching, whose
two angles move in lockstep, gave 0.003–0.024 and errors of 14–39° even from exact orientations)
and ``residual_axis_tilt_deg``, the orientation residual divided by the excitation: the tilt of
the axes that residuals of that size could cause in the least determined direction, a worst case.
On 14 simulated elbow movements (20 s, both angles moving independently over 80° and 45°,
orientations estimated by ``coahrs.estimate``, offline, 9D) every estimate with a figure below
``max_residual_tilt_deg`` = 15 had both axes within 1.7°; those above had errors of 0.6–5.3°.

Quality figures (:attr:`TwoDofAxes.quality`): ``orientation_residual_rms_deg`` (of ``e_ori``),
``rate_residual_rms_dps`` (of ``e_ω`` before normalisation, °/s), ``excitation``
(``sqrt(λ_min(JᵀJ) / N)`` of the normalised residuals per radian of tilt, without unit: small when
the movement leaves a direction of the axes, the offset or the angle undetermined),
``residual_axis_tilt_deg`` (below), ``axis_std_deg_parent``, ``axis_std_deg_child`` (from
``σ² (JᵀJ)⁻¹``, assuming independent residuals: optimistic), ``heading_offset_deg`` and
``axes_angle_deg`` (``γ``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Tuple

import numpy as np

from ..quaternion import quat_rows, quat_to_matrix, valid_rows
from .alignment import CalibrationError, as_rows3, as_unit3, axis_alignment
from .least_squares import (axes_uncertainty, levenberg_marquardt, move_unit, numeric_jacobian,
                            uncertainty_problems)

__all__ = ["TwoDofAxes", "two_dof_axes_laidig2022"]

_LAIDIG_2022 = ("Laidig, Weygers, Seel 2022, Self-calibrating magnetometer-free inertial motion tracking of "
                "2-DoF joints, Sensors 22:9850 (orientation and angular-rate constraints)")

#: The final fit stops at a step below this (rad): well below any figure the fit reports, so that
#: its C twin (core/src/two_dof_axes.c), rounding differently, ends within about the same.
FINAL_TOL = 1e-13

_STARTS = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 1.0, 1.0]])
_STARTS = _STARTS / np.linalg.norm(_STARTS, axis=1, keepdims=True)


@dataclass(frozen=True)
class TwoDofAxes:
    """The two axes of a 2-DoF joint (:func:`two_dof_axes_laidig2022`).

    Attributes
    ----------
    parent_axis : ndarray (3,)
        ``j1``, the first axis, fixed in the parent sensor's axes.
    child_axis : ndarray (3,)
        ``j2``, the second axis, fixed in the child sensor's axes.
    heading_offset_deg : float
        ``δ``: the child's orientations turned by ``δ`` about the vertical share the parent's
        heading (0 when ``heading_offset=False``).
    quality : mapping of str → float
    problems : tuple of str
    """

    parent_axis: np.ndarray
    child_axis: np.ndarray
    heading_offset_deg: float
    quality: Mapping[str, float] = field(default_factory=dict)
    problems: Tuple[str, ...] = ()

    def alignments(self, parent_axis=(0.0, 0.0, 1.0), child_axis=(0.0, 1.0, 0.0), *, parent=(None, None),
                   child=(None, None)):
        """``(parent, child)`` :class:`coahrs.body.alignment.SegmentAlignment` s turning ``j1``
        onto ``parent_axis`` (in the parent segment's axes; default Z, the ISB flexion axis) and
        ``j2`` onto ``child_axis`` (child segment; default Y, the long axis, pronation) by the
        shortest rotations, the rotation about each left free. ``parent``/``child``: ``(sensor,
        segment)`` names."""
        out = []
        for (sensor, segment), j, a, who in ((parent, self.parent_axis, parent_axis, "parent"),
                                             (child, self.child_axis, child_axis, "child")):
            q = {k: v for k, v in self.quality.items() if not k.startswith("axis_std_deg_")}
            q["axis_std_deg"] = self.quality.get(f"axis_std_deg_{who}", float("nan"))
            out.append(axis_alignment(j, as_unit3(f"{who}_axis", a), method="2dof_laidig2022", sensor=sensor,
                                      segment=segment, quality=q, reference=_LAIDIG_2022))
        return tuple(out)


def _rz(delta):
    c, s = np.cos(delta), np.sin(delta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def two_dof_axes_laidig2022(gyr_parent, gyr_child, quat_parent, quat_child, *, heading_offset=True,
                            parent_hint=None, child_hint=None, robust=True, min_excitation=0.04,
                            max_residual_tilt_deg=15.0, max_axis_std_deg=3.0, strict=True,
                            iterations=25, start=None) -> TwoDofAxes:
    """The two axes of a 2-DoF joint in the sensors' axes (Laidig, Weygers, Seel 2022); see
    :mod:`coahrs.body.two_dof_axes`.

    Parameters
    ----------
    gyr_parent, gyr_child : array_like (N, 3)
        Angular rates (rad/s), sensor axes, one time base.
    quat_parent, quat_child : array_like (N, 4)
        The sensors' orientations (sensor → earth, ``[w, x, y, z]``; ENU or NED: the vertical is
        the earth z axis either way), e.g. ``coahrs.estimate`` of each sensor.
    heading_offset : bool
        Estimate the heading offset ``δ`` between the two orientations' earth frames (True, for
        orientations estimated without magnetometers); False: they share one frame (``δ = 0``).
    parent_hint, child_hint : array_like (3,), optional
        Rough directions of ``j1`` (parent sensor's axes) and ``j2`` (child sensor's), to fix each
        axis' sign; default: its largest component positive.
    robust : bool
        Huber-weighted residuals.
    min_excitation, max_residual_tilt_deg, max_axis_std_deg : float
        Below ``excitation``, above ``residual_axis_tilt_deg`` or above an axis' ``axis_std_deg``
        the axes are reported as not determined by the movement (see the module's notes on how
        the defaults were set).
    strict : bool
        Raise a :class:`coahrs.body.alignment.CalibrationError` listing the problems (default);
        False: return them in :attr:`TwoDofAxes.problems`.
    iterations : int
    start : (parent_axis, child_axis, heading_offset_deg, axes_angle_deg), optional
        An estimate to refine instead of searching the grid of starting points: a fit on a window
        that overlaps this one (the C chain's fit, ``core/src/two_dof_axes.c``, follows the axes so, for a
        fraction of the search's cost); the axes' signs come from it unless hints are given.

    Returns
    -------
    TwoDofAxes
    """
    q1 = quat_rows("quat_parent", quat_parent)
    n = q1.shape[0]
    q2 = quat_rows("quat_child", quat_child, n)
    w1 = as_rows3("gyr_parent", gyr_parent, n, what="angular rates shaped (N, 3) in rad/s")
    w2 = as_rows3("gyr_child", gyr_child, n, what="angular rates shaped (N, 3) in rad/s")
    hints = [None if h is None else as_unit3(name, h) for name, h in (("parent_hint", parent_hint),
                                                                       ("child_hint", child_hint))]
    ok = valid_rows(q1) & valid_rows(q2) & np.all(np.isfinite(w1), axis=1) & np.all(np.isfinite(w2), axis=1)
    r1 = quat_to_matrix(q1[ok] / np.linalg.norm(q1[ok], axis=1, keepdims=True))
    r2 = quat_to_matrix(q2[ok] / np.linalg.norm(q2[ok], axis=1, keepdims=True))
    n = r1.shape[0]
    if n < 10:
        raise CalibrationError(f"the signals have {n} usable samples (rows finite in all four); functional "
                               f"calibration of a 2-DoF joint needs a few seconds of movement")
    w1e = np.einsum("nij,nj->ni", r1, w1[ok])
    w2e = np.einsum("nij,nj->ni", r2, w2[ok])
    size = 6 if heading_offset else 5

    w_ref = float(np.sqrt(np.mean(np.sum(w1e ** 2 + w2e ** 2, axis=1))))
    if not w_ref > 0:
        raise CalibrationError("the gyroscopes read zero throughout: the joint did not move")

    def residual_of(r1, r2, w1e, w2e):
        def residual(x):
            j1, j2, delta, gamma = x
            rz = _rz(delta)
            a1 = r1 @ j1
            a2 = (r2 @ j2) @ rz.T
            cross = np.column_stack([a1[:, 1] * a2[:, 2] - a1[:, 2] * a2[:, 1],
                                     a1[:, 2] * a2[:, 0] - a1[:, 0] * a2[:, 2],
                                     a1[:, 0] * a2[:, 1] - a1[:, 1] * a2[:, 0]])
            sin = np.sqrt(np.einsum("ij,ij->i", cross, cross))
            e_ori = np.arctan2(sin, np.einsum("ij,ij->i", a1, a2)) - gamma
            e_rate = np.einsum("ij,ij->i", w2e @ rz.T - w1e, cross) / (np.maximum(sin, 1e-9) * w_ref)
            return np.concatenate([e_ori, e_rate])

        def residuals(x):
            return residual(x), numeric_jacobian(residual, update, x, size)
        return residuals

    def update(x, step):
        j1, j2, delta, gamma = x
        return (move_unit(j1, step[0:2]), move_unit(j2, step[2:4]), delta + (step[5] if size == 6 else 0.0),
                gamma + step[4])

    # The starting points are screened on every few samples, the best few refined there, the best
    # of those on all the samples.
    if start is None:
        every = max(n // 400, 1)
        coarse = residual_of(*(np.ascontiguousarray(a[::every]) for a in (r1, r2, w1e, w2e)))
        deltas = np.deg2rad([0.0, 90.0, 180.0, 270.0]) if heading_offset else [0.0]
        screened = sorted((levenberg_marquardt(coarse, update, (a, b, float(d), 0.5 * np.pi), iterations=3)
                           for a in _STARTS for b in _STARTS for d in deltas), key=lambda r: r[1])
        x0 = min((levenberg_marquardt(coarse, update, r[0], iterations=10) for r in screened[:4]),
                 key=lambda r: r[1])[0]
    else:
        x0 = (as_unit3("start[0]", start[0]), as_unit3("start[1]", start[1]),
              float(np.deg2rad(start[2])) if heading_offset else 0.0, float(np.deg2rad(start[3])))
        hints = [h if h is not None else a for h, a in zip(hints, x0[:2])]
    x, _, weights, e, jac = levenberg_marquardt(residual_of(r1, r2, w1e, w2e), update, x0, robust=robust,
                                                iterations=iterations, tol=FINAL_TOL)
    j1, j2, delta, gamma = x

    lam_min, std1, std2 = axes_uncertainty(e, jac, weights)

    signs = []
    for j, h in ((j1, hints[0]), (j2, hints[1])):
        signs.append(-1.0 if ((j @ h < 0) if h is not None else (j[int(np.argmax(np.abs(j)))] < 0)) else 1.0)
    j1, j2 = j1 * signs[0], j2 * signs[1]
    if signs[0] * signs[1] < 0:
        gamma = np.pi - gamma
    quality = {
        "orientation_residual_rms_deg": float(np.rad2deg(np.sqrt(np.mean(e[:n] ** 2)))),
        "rate_residual_rms_dps": float(np.rad2deg(np.sqrt(np.mean(e[n:] ** 2)) * w_ref)),
        "excitation": float(np.sqrt(lam_min / n)),
        "axis_std_deg_parent": std1,
        "axis_std_deg_child": std2,
        "heading_offset_deg": float(np.rad2deg(np.angle(np.exp(1j * delta)))),
        "axes_angle_deg": float(np.rad2deg(gamma)),
        "samples_used": float(n),
    }
    quality["residual_axis_tilt_deg"] = (quality["orientation_residual_rms_deg"] / quality["excitation"]
                                         if quality["excitation"] > 0 else float("inf"))
    problems = []
    if quality["excitation"] < min_excitation:
        problems.append(
            f"the movement did not excite the joint enough: excitation {quality['excitation']:.3f} "
            f"< {min_excitation:g} (a direction of the axes is left undetermined); move the joint about both of "
            f"its axes, independently and over a wide range, while turning the parent segment too")
    elif quality["residual_axis_tilt_deg"] > max_residual_tilt_deg:
        problems.append(
            f"the orientations fit the joint too loosely for this movement: residual "
            f"{quality['orientation_residual_rms_deg']:.2f}° at excitation {quality['excitation']:.3f} could tilt the "
            f"axes by up to {quality['residual_axis_tilt_deg']:.0f}° (> {max_residual_tilt_deg:g}°); give more "
            f"accurate orientations (offline estimates, magnetometers) or move the joint more widely about both axes")
    problems += uncertainty_problems(std1, std2, max_axis_std_deg)
    if strict and problems:
        raise CalibrationError("2-DoF joint axes: " + "; ".join(problems))
    return TwoDofAxes(j1, j2, quality["heading_offset_deg"] if heading_offset else 0.0, quality, tuple(problems))
