"""Functional calibration of a hinge: the joint axis in both sensors' axes from their gyroscopes
during free movement.

Method: Seel T., Schauer T., Raisch J. (2012), "Joint axis and position estimation from inertial
measurement data by exploiting kinematic constraints", Proc. IEEE Multi-Conference on Systems and
Control (MSC), 45–49. Two segments joined by a hinge rotate relative to each other about one axis,
``j1`` fixed in the parent sensor's axes and ``j2`` in the child sensor's; the angular rates
``ω1``, ``ω2`` (sensor axes) differ by a rate along that axis only, so their components
*perpendicular* to the axis have the same length at every sample (Seel et al., eq. 4):

    ``e_k(j1, j2) = ‖ω1,k × j1‖ − ‖ω2,k × j2‖ = 0``.

``j1`` and ``j2`` minimise ``Σ e_k²`` over the unit sphere (Gauss–Newton, Seel et al. section III,
there on spherical coordinates; here on the sphere's tangent planes, which has no pole).

Robustness and quality, after Olsson F., Kok M., Seel T., Halvorsen K. (2020), "Robust
plug-and-play joint axis estimation using inertial sensors", Sensors 20(12):3534: the residuals
are weighted by the Huber loss (iteratively re-weighted least squares) so that stretches where the
joint is not a clean hinge (soft tissue, impacts) do not pull the axis, and the axes' uncertainty
is read from the Gauss–Newton information ``JᵀJ`` at the solution (``σ² (JᵀJ)⁻¹``), so the user
knows whether the movement was informative enough.

Quality figures (:attr:`HingeAxes.quality`):

- ``residual_rms_dps``: RMS of ``e_k`` (°/s), how well the data fit a hinge;
- ``excitation_dps``: ``sqrt(λ_min(JᵀJ) / N)`` (°/s), the smallest change of the residuals per
  radian of tilt of the axes in their least determined direction: how much the rates vary in the
  directions other than the axis. Near zero when the joint does not move, when the two segments
  move as one rigid body, or when everything turns about one axis;
- ``bias_axis_error_deg``: ``gyr_bias_dps / excitation_dps`` (as an angle): how far a gyroscope
  bias of ``gyr_bias_dps`` (not part of the model; it does not fit the constraint) can tilt the
  axes along their least determined direction — the figure that says whether the movement excited
  the joint enough;
- ``axis_std_deg_parent``, ``axis_std_deg_child``: the standard deviation of each axis' direction
  (°) from ``σ² (JᵀJ)⁻¹``, assuming independent residuals (white noise only; optimistic when a
  bias dominates, which ``bias_axis_error_deg`` covers);
- ``offaxis_rate_dps``: RMS of ``‖ω1 × j1‖`` (°/s), the rate perpendicular to the axis;
- ``sign_coherence`` and ``sign_coherence_other`` (0…1): see below.

**Signs.** ``e`` does not change when ``j1`` or ``j2`` change sign, so the data give four pairs.
The pair is made *consistent* (``j1`` and ``j2`` the same physical direction, so that
``ω2·j2 − ω1·j1`` is the hinge's angular rate): for a consistent pair the rates' components in the
plane perpendicular to the axis, written as complex numbers ``z1``, ``z2`` in bases ``(x, j × x)``
of each sensor, are related by a rotation by the hinge angle, ``z2 = e^{−i(θ − c)} z1`` with
``θ = ∫ (ω2·j2 − ω1·j1) dt``; for an inconsistent pair by a reflection. The sign of ``j2`` kept is
the one for which ``z2 · conj(z1) · e^{iθ}`` keeps its phase best (the *coherence*
``|Σ w| / Σ |w|`` over windows of a few seconds, short enough that a gyroscope bias in ``θ`` does
not matter); when the movement cannot tell (the parent turning about one direction only, as on a
robot arm) that is reported, and ``child_hint`` decides. The common sign of both is fixed by
``parent_hint`` (``j1 · hint > 0``), else by making ``j1``'s largest component positive.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Tuple

import numpy as np

from ..arguments import positive
from .alignment import CalibrationError, as_rows3, as_unit3, axis_alignment
from .least_squares import axes_uncertainty, levenberg_marquardt, move_unit, tangent_basis, uncertainty_problems

__all__ = ["HingeAxes", "hinge_axes_seel2012"]

_SEEL_2012 = ("Seel, Schauer, Raisch 2012, Joint axis and position estimation from inertial measurement "
              "data by exploiting kinematic constraints (IEEE MSC), eq. 4; robust weights and "
              "uncertainty after Olsson, Kok, Seel, Halvorsen 2020, Sensors 20:3534")
_SIGN_WINDOW_S = 4.0


@dataclass(frozen=True)
class HingeAxes:
    """The joint axis of a hinge in both sensors' axes (:func:`hinge_axes_seel2012`).

    Attributes
    ----------
    parent_axis, child_axis : ndarray (3,)
        Unit vectors ``j1`` (parent sensor's axes) and ``j2`` (child sensor's axes), the same
        physical direction.
    quality : mapping of str → float
        See :mod:`coahrs.body.joint_axes`.
    problems : tuple of str
        What makes the estimate unreliable (empty when none); :func:`hinge_axes_seel2012` raises
        them unless ``strict=False``.
    """

    parent_axis: np.ndarray
    child_axis: np.ndarray
    quality: Mapping[str, float] = field(default_factory=dict)
    problems: Tuple[str, ...] = ()

    def alignments(self, joint_axis=(0.0, 0.0, 1.0), *, parent=(None, None), child=(None, None)):
        """``(parent, child)`` :class:`SegmentAlignment` s turning each sensor's axis onto
        ``joint_axis`` (the hinge axis in segment axes, the same in both segments; default the ISB
        mediolateral Z) by the shortest rotation; the rotation about the axis is left free
        (``free_axis``), which shifts the hinge angle's zero only.

        ``parent`` and ``child`` are ``(sensor, segment)`` names for the results.
        """
        a = as_unit3("joint_axis", joint_axis)
        out = []
        for (sensor, segment), j, who in ((parent, self.parent_axis, "parent"), (child, self.child_axis, "child")):
            q = dict(self.quality)
            q["axis_std_deg"] = q.pop(f"axis_std_deg_{who}", float("nan"))
            for k in [k for k in q if k.startswith("axis_std_deg_")]:
                del q[k]
            out.append(axis_alignment(j, a, method="hinge_seel2012", sensor=sensor, segment=segment,
                                      quality=q, reference=_SEEL_2012))
        return tuple(out)


def _residuals(w1, w2, x):
    """``e`` of the pair ``x = (j1, j2)`` and its Jacobian ``(N, 4)`` on the tangent planes."""
    j1, j2 = x
    c1, c2 = np.cross(w1, j1), np.cross(w2, j2)
    n1 = np.maximum(np.linalg.norm(c1, axis=1), 1e-9)
    n2 = np.maximum(np.linalg.norm(c2, axis=1), 1e-9)
    # d‖ω × j‖ along a tangent t of j: −(ω·j)(ω·t) / ‖ω × j‖.
    g1 = -((w1 @ j1) / n1)[:, None] * (w1 @ tangent_basis(j1))
    g2 = ((w2 @ j2) / n2)[:, None] * (w2 @ tangent_basis(j2))
    return n1 - n2, np.hstack([g1, g2])


def _update(x, step):
    return move_unit(x[0], step[:2]), move_unit(x[1], step[2:])


def _solve(w1, w2, x, *, robust, iterations):
    return levenberg_marquardt(lambda y: _residuals(w1, w2, y), _update, x, robust=robust, iterations=iterations)


def _sign_coherence(w1, w2, j1, j2, rate_hz):
    """Coherence (0…1) of ``z2 · conj(z1) · e^{iθ}`` over windows, for the pair ``(j1, j2)``."""
    b1, b2 = tangent_basis(j1), tangent_basis(j2)
    z1 = w1 @ b1[:, 0] + 1j * (w1 @ b1[:, 1])
    z2 = w2 @ b2[:, 0] + 1j * (w2 @ b2[:, 1])
    theta = np.cumsum(w2 @ j2 - w1 @ j1) / rate_hz
    w = z2 * np.conj(z1) * np.exp(1j * theta)
    size = max(int(round(_SIGN_WINDOW_S * rate_hz)), 2)
    total = np.sum(np.abs(w))
    if not total > 0:
        return 0.0
    kept = sum(abs(np.sum(w[k:k + size])) for k in range(0, w.shape[0], size))
    return float(kept / total)


_STARTS = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [-1.0, 1.0, 1.0]])
_STARTS = _STARTS / np.linalg.norm(_STARTS, axis=1, keepdims=True)


def hinge_axes_seel2012(gyr_parent, gyr_child, *, rate_hz, parent_hint=None, child_hint=None, robust=True,
                        gyr_bias_dps=0.5, max_axis_error_deg=3.0, max_residual_dps=3.0, strict=True,
                        iterations=50) -> HingeAxes:
    """The hinge axis in both sensors' axes from their gyroscopes during free movement (Seel,
    Schauer, Raisch 2012; robust, with uncertainty, after Olsson et al. 2020); see
    :mod:`coahrs.body.joint_axes`.

    Parameters
    ----------
    gyr_parent, gyr_child : array_like, shape (N, 3)
        Angular rates (rad/s) of the sensors on the parent and the child segment, on one time
        base. Rows with a non-finite value in either are left out (counted in
        ``quality["samples_used"]``).
    rate_hz : float
        Sampling rate (Hz); used only to resolve the relative sign of the two axes.
    parent_hint : array_like (3,), optional
        A rough direction of the axis in the parent sensor's axes (e.g. ``[0, 0, 1]`` when its z
        axis points roughly to the right): fixes the common sign of both axes. Default: the
        largest component of ``j1`` positive.
    child_hint : array_like (3,), optional
        A rough direction of the same axis in the child sensor's axes: fixes the relative sign
        when the movement cannot (``j2 · child_hint > 0``); default: from the movement.
    robust : bool
        Huber-weighted residuals (Olsson et al. 2020); False: plain least squares (Seel et al.).
    gyr_bias_dps : float
        The gyroscope bias (°/s) left in the rates. A bias does not fit the constraint, and along
        a direction the movement does not determine it tilts the axes by about
        ``gyr_bias_dps / excitation_dps`` rad (``quality["bias_axis_error_deg"]``): the measure of
        whether the movement excited the joint enough. Give less for bias-corrected rates.
    max_axis_error_deg : float
        Above it for ``bias_axis_error_deg`` or either ``axis_std_deg_*`` the axes are reported as
        not determined by the movement.
    max_residual_dps : float
        Above it for ``residual_rms_dps`` the rates are reported as not those of a hinge (another
        joint, sensors that slip, or recordings not on one time base).
    strict : bool
        Raise a :class:`CalibrationError` listing the problems (default); False: return them in
        :attr:`HingeAxes.problems`.
    iterations : int
        Most Levenberg–Marquardt iterations of the final solve.

    Returns
    -------
    HingeAxes
    """
    w1 = as_rows3("gyr_parent", gyr_parent, what="angular rates shaped (N, 3) in rad/s")
    w2 = as_rows3("gyr_child", gyr_child, w1.shape[0], what="angular rates shaped (N, 3) in rad/s")
    rate_hz = positive("rate_hz", rate_hz)
    for name, value in (("gyr_bias_dps", gyr_bias_dps), ("max_axis_error_deg", max_axis_error_deg),
                        ("max_residual_dps", max_residual_dps)):
        if not (np.isscalar(value) and np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a number >= 0, got {name}={value!r}")
    hint1 = None if parent_hint is None else as_unit3("parent_hint", parent_hint)
    hint2 = None if child_hint is None else as_unit3("child_hint", child_hint)
    ok = np.all(np.isfinite(w1), axis=1) & np.all(np.isfinite(w2), axis=1)
    w1, w2 = w1[ok], w2[ok]
    n = w1.shape[0]
    if n < 10:
        raise CalibrationError(f"the gyroscopes have {n} usable samples (rows finite in both); functional "
                               f"calibration of a hinge needs a few seconds of movement")

    best = None
    for a in _STARTS:
        for b in _STARTS:
            cand = _solve(w1, w2, (a, b), robust=False, iterations=8)
            if best is None or cand[1] < best[1]:
                best = cand
    (j1, j2), _, weights, e, jac = _solve(w1, w2, best[0], robust=robust, iterations=iterations)

    lam_min, std1, std2 = axes_uncertainty(e, jac, weights)

    plus = _sign_coherence(w1, w2, j1, j2, rate_hz)
    minus = _sign_coherence(w1, w2, j1, -j2, rate_hz)
    if minus > plus:
        j2, plus, minus = -j2, minus, plus
    flip = (j1 @ hint1 < 0) if hint1 is not None else (j1[int(np.argmax(np.abs(j1)))] < 0)
    if flip:
        j1, j2 = -j1, -j2
    if hint2 is not None and j2 @ hint2 < 0:
        j2, plus, minus = -j2, minus, plus

    excitation = float(np.rad2deg(np.sqrt(lam_min / n)))
    quality = {
        "residual_rms_dps": float(np.rad2deg(np.sqrt(np.mean(e * e)))),
        "excitation_dps": excitation,
        "bias_axis_error_deg": float(np.rad2deg(gyr_bias_dps / excitation)) if excitation > 0 else float("inf"),
        "axis_std_deg_parent": std1,
        "axis_std_deg_child": std2,
        "offaxis_rate_dps": float(np.rad2deg(np.sqrt(np.mean(np.sum(np.cross(w1, j1) ** 2, axis=1))))),
        "sign_coherence": plus,
        "sign_coherence_other": minus,
        "samples_used": float(n),
    }
    problems = []
    if quality["bias_axis_error_deg"] > max_axis_error_deg:
        problems.append(
            f"the movement did not excite the joint enough: excitation {excitation:.2f} °/s, so a gyroscope bias "
            f"of {gyr_bias_dps:g} °/s could tilt the axes by {quality['bias_axis_error_deg']:.1f}° "
            f"(> {max_axis_error_deg:g}°); move the joint through its range while turning the parent segment "
            f"in other directions too (or give gyr_bias_dps= for bias-corrected rates)")
    problems += uncertainty_problems(std1, std2, max_axis_error_deg)
    if quality["residual_rms_dps"] > max_residual_dps:
        problems.append(f"the rates do not fit a hinge: residual {quality['residual_rms_dps']:.2f} °/s "
                        f"> {max_residual_dps:g} °/s (a joint of more degrees of freedom, a sensor that slips, "
                        f"or two recordings not on one time base)")
    if hint2 is None and plus - minus < 0.1:
        problems.append(f"the relative sign of the two axes is not resolved by the movement (coherence "
                        f"{plus:.2f} vs {minus:.2f}): move the parent segment about more than one axis, or "
                        f"give child_hint=")
    if strict and problems:
        raise CalibrationError("hinge axis: " + "; ".join(problems))
    return HingeAxes(j1, j2, quality, tuple(problems))
