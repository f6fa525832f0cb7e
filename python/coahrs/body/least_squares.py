"""Levenberg–Marquardt on a manifold (unit axes, angles), with optional Huber weights: the solver
of the functional calibrations of :mod:`coahrs.body.joint_axes`.

The parameters ``x`` are whatever the caller's ``update(x, step)`` understands (a pair of unit
vectors moved on their tangent planes, an angle); ``residuals(x)`` returns the residual vector and
its Jacobian with respect to ``step`` at ``step = 0``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["HUBER_K", "huber_weights", "levenberg_marquardt", "numeric_jacobian", "tangent_basis", "move_unit",
           "axes_uncertainty", "uncertainty_problems"]

#: Huber's constant: 95 % efficiency for Gaussian residuals.
HUBER_K = 1.345


def tangent_basis(j) -> np.ndarray:
    """Two unit vectors perpendicular to the unit vector ``j`` and to each other, ``(3, 2)``; a
    fixed function of ``j``, so that a step and its Jacobian use the same basis."""
    x, y, z = float(j[0]), float(j[1]), float(j[2])
    # j × e_k for the axis e_k least parallel to j, then j × a (written out: np.cross is slow on 3-vectors).
    k = int(np.argmin((abs(x), abs(y), abs(z))))
    a = ((0.0, z, -y), (-z, 0.0, x), (y, -x, 0.0))[k]
    na = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) ** 0.5
    a0, a1, a2 = a[0] / na, a[1] / na, a[2] / na
    return np.array([[a0, y * a2 - z * a1], [a1, z * a0 - x * a2], [a2, x * a1 - y * a0]])


def move_unit(j, step2) -> np.ndarray:
    """The unit vector ``j`` moved by ``step2`` (2,) (rad) along its tangent plane."""
    n = j + tangent_basis(j) @ step2
    return n / np.linalg.norm(n)


def huber_weights(e) -> np.ndarray:
    """IRLS weights of the Huber loss, its threshold ``HUBER_K`` times the residuals' robust scale
    (1.4826 × median absolute deviation)."""
    scale = 1.4826 * np.median(np.abs(e - np.median(e)))
    if not scale > 0:
        return np.ones_like(e)
    c = HUBER_K * scale
    a = np.abs(e)
    return np.where(a <= c, 1.0, c / np.maximum(a, 1e-300))


def numeric_jacobian(residual, update, x, size, h=1e-6) -> np.ndarray:
    """Central-difference Jacobian ``(N, size)`` of ``residual(update(x, step))`` at ``step = 0``."""
    cols = []
    for k in range(size):
        d = np.zeros(size)
        d[k] = h
        cols.append((residual(update(x, d)) - residual(update(x, -d))) / (2.0 * h))
    return np.column_stack(cols)


def levenberg_marquardt(residuals, update, x, *, robust=False, iterations=50, tol=1e-10):
    """Minimise ``Σ w e(x)²`` from ``x``.

    Parameters
    ----------
    residuals : callable
        ``x → (e (N,), J (N, p))``.
    update : callable
        ``(x, step (p,)) → x``.
    x : parameters
    robust : bool
        Huber weights, re-computed each iteration (iteratively re-weighted least squares).
    iterations : int
    tol : float
        Stop when the step's norm falls below it.

    Returns
    -------
    (x, cost, weights, e, J)
    """
    lam = 1e-6
    e, jac = residuals(x)
    weights = np.ones(e.shape[0])
    cost = float(np.sum(e * e))
    for it in range(iterations):
        if robust and it > 0:
            weights = huber_weights(e)
            cost = float(np.sum(weights * e * e))
        h = jac.T @ (weights[:, None] * jac)
        g = jac.T @ (weights * e)
        while True:
            step = -np.linalg.solve(h + lam * np.diag(np.diag(h) + 1e-12), g)
            x_new = update(x, step)
            e_new, jac_new = residuals(x_new)
            cost_new = float(np.sum(weights * e_new * e_new))
            if cost_new <= cost or lam > 1e8:
                break
            lam *= 10.0
        if not cost_new <= cost:
            if robust and it == 0:
                # the unweighted start is its own minimum: on to the weights, damping afresh
                lam = 1e-6
                continue
            break
        x, e, jac, cost = x_new, e_new, jac_new, cost_new
        lam = max(lam / 10.0, 1e-9)
        # robust: not before the weights have been applied once (the first iteration is unweighted,
        # and from a start at the unweighted minimum its step is tiny; stopping there would leave
        # the fit unweighted or not by a rounding of that step)
        if np.linalg.norm(step) < tol and not (robust and it == 0):
            break
    return x, cost, weights, e, jac


def axes_uncertainty(e, jac, weights):
    """``(λ_min, std1_deg, std2_deg)`` at a solution whose first four parameters are two unit axes
    moved on their tangent planes: the smallest eigenvalue of ``JᵀJ``, and each axis' standard
    deviation (°) from ``σ² (JᵀWJ)⁻¹`` with ``σ²`` the weighted residual variance (independent
    residuals assumed)."""
    info = jac.T @ (weights[:, None] * jac)
    sigma2 = float(np.sum(weights * e * e) / max(e.shape[0] - jac.shape[1], 1))
    lam_min = float(max(np.linalg.eigvalsh(jac.T @ jac)[0], 0.0))
    try:
        cov = sigma2 * np.linalg.inv(info)
    except np.linalg.LinAlgError:
        return lam_min, float("inf"), float("inf")
    return (lam_min, float(np.rad2deg(np.sqrt(max(np.trace(cov[0:2, 0:2]), 0.0)))),
            float(np.rad2deg(np.sqrt(max(np.trace(cov[2:4, 2:4]), 0.0)))))


def uncertainty_problems(std1_deg, std2_deg, limit_deg) -> list:
    """``[message]`` when either axis' standard deviation exceeds ``limit_deg``, else ``[]``."""
    worst = max(std1_deg, std2_deg)
    if worst > limit_deg:
        return [f"the axes are uncertain: standard deviation {worst:.2f}° > {limit_deg:g}°; "
                f"record a longer or more varied movement"]
    return []
