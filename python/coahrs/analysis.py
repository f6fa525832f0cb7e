"""Linearised analysis of the observer (eqs. 18–21): loop gains and crossover frequencies.

For a small error the observer is a first-order complementary filter per axis,
``F1 = K/(s + K)`` on the LMA output and ``F2 = s/(s + K)`` on the integrated gyroscope, with

    K = (k_sat/ρ + k_lin) · G

where ``k_sat/ρ + k_lin`` is the observer's own gain inside the boundary layer (the switching
term is linear there) and ``G`` is the fraction of an attitude error that one LMA step reports:
linearising steps 5–6, an error ``e`` (earth frame) gives ``q_er = α (JᵀJ + λI)⁻¹ JᵀJ e``, so
``G = α μ/(μ + λ)`` along each eigen-axis of ``JᵀJ`` (eigenvalue ``μ``). With the accelerometer and
magnetometer at rest, ``JᵀJ = 4(I − g gᵀ) + 4w²(I − m mᵀ)``: the two tilt axes have ``μ`` of about
4–8, the axis about the vertical only ``≈ 4w² cos²θ``, so a large λ slows heading far more than
inclination. Outside the boundary layer the switching term is a bounded correction of at most
``2·k_sat`` rad/s per axis, and only ``k_lin · G`` is a linear gain. See ``docs/algorithm.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _core
from .magnetic import mag_reference

__all__ = ["LoopGains", "loop_gains", "crossover_hz"]


@dataclass
class LoopGains:
    """Linearised gains of the observer loop for one parameter set.

    Attributes
    ----------
    axes : ndarray, shape (3, 3)
        Rows: the eigen-axes of the LMA (earth frame NED), ordered heading, tilt, tilt.
    lma_gain : ndarray, shape (3,)
        ``G`` per axis: the fraction of an error one LMA step measures.
    k_rad_s : ndarray, shape (3,)
        ``K = (k_sat/ρ + k_lin)·G`` per axis (rad/s): inside the boundary layer.
    k_linear_rad_s : ndarray, shape (3,)
        ``k_lin·G`` per axis (rad/s): the linear gain that remains outside the boundary layer.
    max_switching_rate_rad_s : float
        ``2·k_sat``: the most the saturated switching term corrects per second and axis.
    """

    axes: np.ndarray
    lma_gain: np.ndarray
    k_rad_s: np.ndarray
    k_linear_rad_s: np.ndarray
    max_switching_rate_rad_s: float

    @property
    def crossover_hz(self) -> np.ndarray:
        """Crossover frequency ``K/2π`` (Hz) per axis, inside the boundary layer."""
        return self.k_rad_s / (2.0 * math.pi)

    @property
    def crossover_linear_hz(self) -> np.ndarray:
        """Crossover frequency ``k_lin·G/2π`` (Hz) per axis, outside the boundary layer."""
        return self.k_linear_rad_s / (2.0 * math.pi)


def loop_gains(*, inclination_deg: float = 60.0, with_mag: bool = True, **params) -> LoopGains:
    """Linearised loop gains per axis for the given parameters (defaults for those not given).

    Parameters
    ----------
    inclination_deg : float
        Magnetic inclination θ used for the reference field (deg).
    with_mag : bool
        False for 6D operation (no magnetometer rows: no correction about the vertical).
    **params
        ``k_sat``, ``k_lin``, ``boundary_layer``, ``lma_lambda``, ``lma_alpha``, ``mag_weight``
        (first axis of vector gains is used).
    """
    from .observer import default_params

    p = default_params("paper")          # the linearised loop is the paper observer's
    unknown = set(params) - set(p)
    if unknown:
        raise ValueError(f"unknown parameter {sorted(unknown)[0]!r}")
    p.update(params)
    k_sat = float(np.ravel(p["k_sat"])[0])
    k_lin = float(np.ravel(p["k_lin"])[0])
    rho = float(p["boundary_layer"])
    lam = float(p["lma_lambda"])
    alpha = float(p["lma_alpha"])
    w = float(p["mag_weight"]) if with_mag else 0.0
    if not (rho > 0 and lam > 0 and 0 < alpha <= 1):
        raise ValueError(f"boundary_layer and lma_lambda must be > 0 and lma_alpha in (0, 1], "
                         f"got {rho!r}, {lam!r}, {alpha!r}")
    g = np.array([0.0, 0.0, -1.0])
    m = mag_reference(inclination_deg, frame="NED")
    normal = 4.0 * (np.eye(3) - np.outer(g, g)) + 4.0 * w * w * (np.eye(3) - np.outer(m, m))
    mu, vecs = np.linalg.eigh(normal)           # ascending: the smallest is about the vertical
    gain = alpha * mu / (mu + lam)
    k_obs = _core.crossover_rad_s(k_sat, k_lin, rho)
    return LoopGains(axes=vecs.T, lma_gain=gain, k_rad_s=k_obs * gain, k_linear_rad_s=k_lin * gain,
                     max_switching_rate_rad_s=2.0 * k_sat)


def crossover_hz(k_sat=None, k_lin=None, boundary_layer=None) -> float:
    """Crossover frequency (Hz) of the observer alone, eqs. 18–21: ``(k_sat/ρ + k_lin) / 2π``.

    This is the loop gain when the LMA reports the whole error (``G = 1``: small λ); see
    :func:`loop_gains` for the per-axis values with the LMA's damping. Arguments default to the
    default parameters (first axis).
    """
    from .observer import default_params

    d = default_params("paper")
    ks = d["k_sat"][0] if k_sat is None else float(k_sat)
    kl = d["k_lin"][0] if k_lin is None else float(k_lin)
    rho = d["boundary_layer"] if boundary_layer is None else float(boundary_layer)
    for name, value, given in (("k_sat", ks, k_sat), ("k_lin", kl, k_lin)):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite gain >= 0 (1/s), got {given!r}")
    if not (math.isfinite(rho) and rho > 0):
        raise ValueError(f"boundary_layer must be > 0, got {boundary_layer!r}")
    return _core.crossover_rad_s(ks, kl, rho) / (2.0 * math.pi)
