"""The complementary observer in plain NumPy, to be read next to the paper.

This is the readable twin of the C core (``core/src/lma.c``, ``core/src/paper.c``): same
algorithm, same names, one function per equation group, and the tests hold the C core to it within
1e-10 on random inputs.  It is slow (a Python loop over samples); use :func:`coahrs.estimate` for
real work.

The paper variant is :class:`ReferenceObserver` (eqs. 1, 7–13 and Section II-C); the extended
variant (``coahrs_update_extended`` in ``core/src/extended.c``: bias-corrected prediction, rest detection,
accelerometer filter, earth-frame error, magnetic-disturbance handling) is
:class:`ExtendedReferenceObserver`, which takes the C parameter dict of
``coahrs._core.default_params("extended")`` and exposes the C state fields under the names of
the binding's state dict (``Observer.state``).

Reference: H. Fourati, N. Manamanni, L. Afilal, Y. Handrich, "Complementary Observer for Body
Segments Motion Capturing by Inertial and Magnetic Sensors", IEEE/ASME Trans. Mechatronics 19(1),
2014.  The points the paper leaves open and how they are settled here are in
``docs/algorithm.md``; conventions (Hamilton, ``[w, x, y, z]``, sensor → earth, specific force)
in ``docs/conventions.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .magnetic import mag_reference
from .quaternion import quat_conj, quat_from_matrix, quat_from_rotvec, quat_mul, quat_normalize, quat_rotate, skew

__all__ = [
    "reference_vectors",
    "lma_step",
    "attitude_from_vectors",
    "predict",
    "error_quaternion",
    "saturation",
    "correction_quaternions",
    "crossover_rad_s",
    "ReferenceParams",
    "ReferenceObserver",
    "estimate",
    "lowpass_gain",
    "rotate_inverse",
    "clamp",
    "dip_angle",
    "heading_error",
    "earth_error_quaternion",
    "earth_correction_quaternions",
    "butterworth_coeffs",
    "acc_filter_step",
    "acc_filter_init",
    "acc_filter_level",
    "EXTENDED_STATE_FIELDS",
    "ExtendedReferenceObserver",
    "estimate_extended",
]

FLAG_INITIALISED = 1 << 0
FLAG_NO_ACC = 1 << 1
FLAG_NO_MAG = 1 << 2
FLAG_BAD_GYR = 1 << 3
FLAG_BAD_DT = 1 << 4
FLAG_SATURATED = 1 << 5
FLAG_UNINITIALISED = 1 << 6
# Extended variant only:
FLAG_REST = 1 << 7
FLAG_ACC_DISTURBED = 1 << 8
FLAG_MAG_DISTURBED = 1 << 9
FLAG_MAG_NEW_FIELD = 1 << 10
FLAG_GYR_SATURATED = 1 << 11
FLAG_GAP = 1 << 12
FLAG_HEADING_SET = 1 << 13
FLAG_BIAS_CONVERGED = 1 << 14

#: Sine of the angle below which two directions count as parallel (the C core's COAHRS_PARALLEL_TOL).
PARALLEL_TOL = 1e-6


_REAL_MAX = float(np.finfo(np.float64).max)  # C: COAHRS_REAL_MAX (double build)

def reference_vectors(frame: str, inclination_rad: float):
    """Earth-frame unit reference vectors ``(acc_ref, mag_ref)`` (eq. 16 and eq. 17's ``g``).

    ``acc_ref`` is the direction the accelerometer reads at rest, *up*, because real sensors report
    specific force (the paper's ``g = [0 0 9.81]`` in NED would be the opposite sign).
    ``mag_ref`` is the field direction with inclination θ (positive below the horizon) and zero
    declination: NED ``[cos θ, 0, sin θ]``, ENU ``[0, cos θ, −sin θ]``.
    """
    if frame == "NED":
        acc_ref = np.array([0.0, 0.0, -1.0])
    elif frame == "ENU":
        acc_ref = np.array([0.0, 0.0, 1.0])
    else:
        raise ValueError(f"frame must be 'NED' or 'ENU', got {frame!r}")
    return acc_ref, mag_reference(np.degrees(inclination_rad), frame=frame)


def _unit(v):
    n = np.linalg.norm(v)
    if not (np.isfinite(n) and n > 0.0):
        return None
    return v / n


def lma_step(q, acc, mag, acc_ref, mag_ref, *, lma_lambda, lma_alpha, mag_weight):
    """One Levenberg–Marquardt iteration, Section II-C steps 1–7, linearised at ``q``.

    Steps 2–4 work in the earth frame: with ``f^N = R(q) f̂`` and ``h^N = R(q) ĥ`` the residual is
    ``z = [w (m − h^N); g − f^N]`` and the Jacobian ``J = −2 [w [h^N]×; [f^N]×]``.  That Jacobian
    is the derivative of the residual for a *left* (earth-frame) correction, ``R([1, e]) v ≈
    v + 2 e × v``, so step 7 is ``q_m = [1, q_er] ⊗ q`` — the paper's ``q ⊗ [1, q_er]`` would apply an
    earth-frame vector in body axes and fail for large angles.  Both measured vectors are
    normalised so that the magnetometer is not swamped by the accelerometer's 9.81; ``w`` is the
    explicit relative weight.  ``mag=None`` uses gravity only (the rows of ``h`` are dropped).
    """
    f_b = _unit(np.asarray(acc, dtype=float))
    f_n = quat_rotate(q, f_b)                                   # step 2
    rows_z = [acc_ref - f_n]                                    # step 3: f_e = g − f^N
    rows_j = [-2.0 * skew(f_n)]                                 # step 4
    if mag is not None:
        h_n = quat_rotate(q, _unit(np.asarray(mag, dtype=float)))
        rows_z.insert(0, mag_weight * (mag_ref - h_n))          # h_e = m − h^N, weighted
        rows_j.insert(0, -2.0 * mag_weight * skew(h_n))
    z = np.concatenate(rows_z)
    jac = np.vstack(rows_j)
    normal = jac.T @ jac + lma_lambda * np.eye(3)              # step 5: O* = (JᵀJ + λI)⁻¹ Jᵀ
    q_er = lma_alpha * np.linalg.solve(normal, jac.T @ z)       # step 6
    # Step 7, left product; normalised so that repeated iterations stay on the unit sphere.
    return quat_normalize(quat_mul(quat_normalize(np.concatenate([[1.0], q_er])), q))


def attitude_from_vectors(acc, mag, acc_ref, mag_ref):
    """Closed-form attitude from one sample (TRIAD with gravity as the exact vector).

    Used to initialise the observer so that the output is right from the first sample.  Without a
    magnetometer, the shortest rotation that maps the measured specific force onto ``acc_ref``.
    Returns ``None`` when the vectors cannot define an attitude (zero, non-finite, parallel).
    """
    f_b = _unit(np.asarray(acc, dtype=float))
    if f_b is None:
        return None
    if mag is None:
        # Shortest arc f_b → acc_ref: q = normalise([1 + f·g, f × g]); opposite vectors need an
        # explicit axis perpendicular to f_b.
        d = float(f_b @ acc_ref)
        if 1.0 + d < PARALLEL_TOL:
            axis = np.cross(f_b, [1.0, 0.0, 0.0])
            if np.linalg.norm(axis) < 1e-6:
                axis = np.cross(f_b, [0.0, 1.0, 0.0])
            return np.concatenate([[0.0], axis / np.linalg.norm(axis)])
        return quat_normalize(np.concatenate([[1.0 + d], np.cross(f_b, acc_ref)]))
    h_b = _unit(np.asarray(mag, dtype=float))
    if h_b is None:
        return None
    b2 = _unit(np.cross(f_b, h_b))
    if b2 is None or np.linalg.norm(np.cross(f_b, h_b)) < PARALLEL_TOL:
        return None
    r2 = _unit(np.cross(acc_ref, mag_ref))
    body = np.column_stack([f_b, b2, np.cross(f_b, b2)])
    earth = np.column_stack([acc_ref, r2, np.cross(acc_ref, r2)])
    return quat_from_matrix(earth @ body.T)


def predict(q, gyr, dt):
    """Integrate eq. 1 over one sample with the rate held constant: ``q ⊗ exp(½ ω dt)``."""
    return quat_mul(q, quat_from_rotvec(np.asarray(gyr, dtype=float) * dt))


def error_quaternion(q, q_m):
    """Eq. 12: ``q_e = q̄ ⊗ q_m``, the error in body axes, taken as the shortest rotation (``w ≥ 0``)."""
    q_e = quat_mul(quat_conj(q), q_m)
    return -q_e if q_e[0] < 0.0 else q_e


def saturation(x):
    """Eq. 13 with its inequality signs restored: element-wise ``clip(x, −1, 1)``."""
    return np.clip(x, -1.0, 1.0)


def correction_quaternions(q_e, k_sat, k_lin, boundary_layer, dt, axis=None, axis_scale=1.0, k_floor=0.0):
    """Eqs. 9–11: switching ``δ_K1`` and linear ``δ_K2`` corrections as unit quaternions.

    The gains are rates (1/s), so the per-sample gains of eq. 11 are ``k·dt``: the result does not
    change with the sampling rate.  The scalar parts are 1 (small incremental rotations) and eq. 9
    normalises them (forced normalisation).  With ``axis`` (a unit vector), the components of
    ``sat(q_e/ρ)`` and of ``q_e`` along it are scaled by ``axis_scale`` first (a slower
    magnetometer: the heading part of the correction stands for its longer interval). ``k_floor``:
    the least per-sample linear gain (the initialisation phase, ``init_time``).
    Returns ``(δ_K1, δ_K2, saturated)``.
    """
    v = q_e[1:]
    s = saturation(v / boundary_layer)
    saturated = bool(np.any(np.abs(v) > boundary_layer))
    if axis is not None and axis_scale != 1.0:
        s = s + (axis_scale - 1.0) * float(s @ axis) * axis
        v = v + (axis_scale - 1.0) * float(v @ axis) * axis
    # k·dt capped at 1 (the whole error in one sample) for the first sample after a long outage.
    chi1 = np.concatenate([[1.0], np.clip(np.asarray(k_sat) * dt, 0.0, 1.0) * s])
    chi2 = np.concatenate([[1.0], np.maximum(np.clip(np.asarray(k_lin) * dt, 0.0, 1.0), k_floor) * v])
    return quat_normalize(chi1), quat_normalize(chi2), saturated


def crossover_rad_s(k_sat, k_lin, boundary_layer):
    """Linearised loop gain ``K`` of eqs. 18–21 (rad/s) for one axis.

    Inside the boundary layer the switching term is linear, ``k_sat·q_e/ρ``, and the two
    corrections add, so a small error angle φ decays as ``φ̇ = −(k_sat/ρ + k_lin) φ``:
    ``F1 = K/(s + K)`` on the LMA output, ``F2 = s/(s + K)`` on the gyroscope, crossover ``K/2π`` Hz.
    """
    return k_sat / boundary_layer + k_lin


@dataclass
class ReferenceParams:
    """Parameters with the same names, units and meaning as the C ``CoahrsParams``."""

    frame: str = "NED"
    k_sat: tuple = (0.0, 0.0, 0.0)
    k_lin: tuple = (1.0, 1.0, 1.0)
    boundary_layer: float = 0.01
    lma_lambda: float = 0.01
    lma_alpha: float = 1.0
    lma_iterations: int = 1
    mag_weight: float = 1.0
    mag_inclination: float = np.radians(60.0)
    mag_inclination_from_data: bool = True
    mount_gyr: np.ndarray = field(default_factory=lambda: np.eye(3))
    mount_acc: np.ndarray = field(default_factory=lambda: np.eye(3))
    mount_mag: np.ndarray = field(default_factory=lambda: np.eye(3))
    gyr_range: float = 0.0
    max_dt: float = 1.0
    init_time: float = 0.0


def gyr_saturated(gyr, gyr_range) -> bool:
    """A raw (sensor-axes) gyro reading at or beyond the measuring range on any axis (0: no test)."""
    return gyr_range > 0.0 and bool(np.any(np.abs(np.asarray(gyr, dtype=float)) >= gyr_range))


def gap_restart(observer, dt) -> int:
    """``coahrs_observer_update``'s gap test, before either variant: a finite dt above ``max_dt`` (s,
    0: no limit; a non-finite one is BAD_DT) on an initialised observer clears ``initialised`` (the attitude is set again from this
    sample's vectors) and returns ``FLAG_GAP``."""
    max_dt = observer.p["max_dt"] if isinstance(observer.p, dict) else observer.p.max_dt
    if max_dt > 0.0 and math.isfinite(dt) and dt > max_dt and observer.initialised:
        observer.initialised = False
        return FLAG_GAP
    return 0


class ReferenceObserver:
    """Sample-by-sample observer: prediction (eq. 1), LMA (II-C), correction (eqs. 7–13)."""

    def __init__(self, params: ReferenceParams, quat0=None):
        self.p = params
        self.acc_ref, self.mag_ref_fixed = reference_vectors(params.frame, params.mag_inclination)
        self.reset(quat0)

    def reset(self, quat0=None):
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.acc_elapsed = 0.0
        self.mag_elapsed = 0.0
        self.acc_interval = 0.0
        self.mag_interval = 0.0
        self.initialised = quat0 is not None
        if quat0 is not None:
            self.quat = quat_normalize(np.asarray(quat0, dtype=float))
        self.mag_ref_set = not self.p.mag_inclination_from_data
        self.mag_ref = self.mag_ref_fixed.copy() if self.mag_ref_set else np.zeros(3)
        self.heading_pending = False  # an explicit attitude's heading is the caller's
        # time of the accelerometer corrections since a start (init_time): an explicit one weighs nothing
        self.start_time = 0.0 if quat0 is not None else 1e30

    def _learn_mag_ref(self, f_b, h_b):
        # The dip angle is the angle between the field and the horizontal plane: sin θ = −f̂·ĥ.
        s = float(np.clip(-(f_b @ h_b), -1.0, 1.0))
        self.mag_ref = reference_vectors(self.p.frame, np.arcsin(s))[1]
        self.mag_ref_set = True

    def update(self, gyr, acc, mag, dt):
        gap = gap_restart(self, dt)
        return self._update(gyr, acc, mag, dt) | gap

    def _update(self, gyr, acc, mag, dt):
        p = self.p
        flags = FLAG_GYR_SATURATED if gyr_saturated(gyr, p.gyr_range) else 0
        gyr = p.mount_gyr @ np.asarray(gyr, dtype=float)
        acc = p.mount_acc @ np.asarray(acc, dtype=float)
        f_b = _unit(acc)
        h_b = None
        if mag is not None:
            h_b = _unit(p.mount_mag @ np.asarray(mag, dtype=float))
            if h_b is not None and f_b is not None and np.linalg.norm(np.cross(f_b, h_b)) < PARALLEL_TOL:
                h_b = None
        if h_b is None:
            flags |= FLAG_NO_MAG
        if f_b is None:
            flags |= FLAG_NO_ACC
        if f_b is not None and h_b is not None and not self.mag_ref_set:
            self._learn_mag_ref(f_b, h_b)
        if h_b is not None and not self.mag_ref_set:
            h_b = None
            flags |= FLAG_NO_MAG

        if not self.initialised:
            if f_b is None:
                return flags | FLAG_UNINITIALISED
            q0 = attitude_from_vectors(f_b, h_b, self.acc_ref, self.mag_ref)
            self.quat = q0
            self.start_time = dt if np.isfinite(dt) and dt > 0.0 else 0.01  # one measured attitude
            self.initialised = True
            self.heading_pending = h_b is None  # gravity alone: the heading is arbitrary
            return flags | FLAG_INITIALISED

        q = self.quat
        if not (np.isfinite(dt) and dt > 0.0):
            # Without a time step neither the integration nor the per-sample gains k·dt exist.
            self.quat = q
            return flags | FLAG_BAD_DT
        # A correction stands for the time since the previous accelerometer sample (sensor_step).
        dt_acc, self.acc_elapsed, self.acc_interval = sensor_step(self.acc_elapsed, self.acc_interval,
                                                                  f_b is not None, dt)
        dt_mag, self.mag_elapsed, self.mag_interval = sensor_step(self.mag_elapsed, self.mag_interval,
                                                                  h_b is not None, dt)
        q_pred = predict(q, gyr, dt) if np.all(np.isfinite(gyr)) else None
        if q_pred is not None and np.all(np.isfinite(q_pred)):
            q = q_pred
        else:
            # Non-finite rate, or a finite one so large that the rotation angle overflows.
            flags |= FLAG_BAD_GYR
        if f_b is not None:
            q_m = q
            for _ in range(p.lma_iterations):
                q_m = lma_step(q_m, f_b, h_b, self.acc_ref, self.mag_ref, lma_lambda=p.lma_lambda,
                               lma_alpha=p.lma_alpha, mag_weight=p.mag_weight)
            q_e = error_quaternion(q, q_m)
            r = 1.0
            if h_b is not None and dt_mag > dt_acc:
                # A magnetometer slower than the accelerometer: only its samples see the heading,
                # the part of the corrections about f_b; it stands for dt_mag, so it is scaled by
                # dt_mag/dt_acc (capped so that the linear correction steps at most the whole error).
                k_max = float(np.max(p.k_lin))
                r = dt_mag / dt_acc
                if k_max * dt_acc * r > 1.0:
                    r = 1.0 / (k_max * dt_acc) if k_max * dt_acc < 1.0 else 1.0
            k_floor = 0.0
            if p.init_time > 0.0 and self.start_time < p.init_time:
                # the initialisation phase, as Fusion's ramp: the linear gains at least 20/s, falling
                # linearly to nothing at init_time (paper.c: COAHRS_INIT_GAIN)
                self.start_time += dt_acc
                k_floor = dt_acc * 20.0 * (1.0 - self.start_time / p.init_time)
            d1, d2, sat = correction_quaternions(q_e, p.k_sat, p.k_lin, p.boundary_layer, dt_acc, f_b, r, k_floor)
            if sat:
                flags |= FLAG_SATURATED
            q = quat_mul(quat_mul(q, d1), d2)                   # eq. 7 on the side where q_e lives
        if self.heading_pending and h_b is not None and f_b is not None:
            # The first magnetometer sample after a start from gravity alone sets the heading.
            q = set_heading(p.frame, quat_normalize(q), h_b)
            self.heading_pending = False
            flags |= FLAG_HEADING_SET
        self.quat = quat_normalize(q)
        return flags


def estimate(gyr, acc, mag, *, dt, params: ReferenceParams | None = None, quat0=None):
    """Run :class:`ReferenceObserver` over a recording; ``dt`` is a scalar or an ``(N,)`` array."""
    obs = ReferenceObserver(params or ReferenceParams(), quat0)
    n = len(gyr)
    dts = np.broadcast_to(np.asarray(dt, dtype=float), (n,))
    out = np.empty((n, 4))
    flags = np.empty(n, dtype=np.uint32)
    for i in range(n):
        flags[i] = obs.update(gyr[i], acc[i], None if mag is None else mag[i], dts[i])
        out[i] = obs.quat
    return out, flags


# =============================================================================================
# Extended variant: the twin of coahrs_update_extended (core/src/extended.c) and its units
# (rest.h, bias.h, acc_filter.h/.c, mag_monitor.h/.c, hard_iron.c)
# (docs/algorithm.md, "Extended variant").  The CO structure is kept — gyro prediction (eq. 1), an
# LMA measurement (Section II-C) and the switching + linear corrections (eqs. 9–11, 13) — with a
# bias-corrected rate, the accelerometer low-passed in an almost inertial frame, the error taken in
# the earth frame so that the magnetometer corrects heading only, and disturbed samples left out.
#
# Scalars are Python floats and go through :mod:`math`, which calls the same C library functions
# (exp, sin, asin, atan2) as the core; 3-vectors and quaternions are NumPy arrays.
# =============================================================================================

#: Machine epsilon of a double (the C core's COAHRS_EPS).
EPS = float(np.finfo(float).eps)

#: Names of the parameters after ``variant`` in the C ``CoahrsParams`` (same order).
EXTENDED_PARAM_FIELDS = (
    "acc_filter_tau", "acc_rejection", "acc_rejection_norm", "acc_rejection_gyr",
    "bias_at_rest", "rest_gyr_th", "rest_acc_th", "rest_min_time", "rest_filter_tau", "bias_rest_tau",
    "bias_in_motion", "bias_gain", "bias_gain_head", "bias_acc_tol", "bias_gyr_max", "bias_max", "warmup_k_lin_head", "warmup_bias_gain_head",
    "mag_rejection", "mag_norm_tol", "mag_dip_tol", "mag_ref_tau", "mag_disturbed_gain",
    "mag_recover_time", "mag_new_field_time",
    "mag_hard_iron_tracking", "mag_hard_iron_tau", "mag_hard_iron_min_spread", "mag_hard_iron_max_error", "mag_hard_iron_max_residual",
    "gyr_range", "max_dt", "init_time", "bias_sigma_motion", "bias_forgetting_time", "bias_sigma_init",
    "acc_filter_tau_clean", "acc_clean_tol",
)
_SWITCH_FIELDS = ("mag_inclination_from_data", "acc_rejection", "bias_at_rest", "bias_in_motion", "mag_rejection",
                  "mag_hard_iron_tracking")
_PARAM_FIELDS = ("frame", "variant", "k_sat", "k_lin", "boundary_layer", "lma_lambda", "lma_alpha",
                 "lma_iterations", "mag_weight", "mag_inclination", "mag_inclination_from_data",
                 "mount_gyr", "mount_acc", "mount_mag") + EXTENDED_PARAM_FIELDS

#: The C ``CoahrsState`` fields (names of ``coahrs._core.Observer.get_state()``) and their sizes;
#: 1 is a scalar, carried as a 1-element array in the state dict as the binding does.
EXTENDED_STATE_FIELDS = {
    "quat": 4, "mag_ref": 3, "initialised": None, "mag_ref_set": None, "heading_pending": None, "last_error": 3,
    "last_flags": None,
    "gyr_bias": 3, "bias_rested": 1, "bias_p": 9, "bias_r_lp": 12, "bias_rb_lp": 4, "bias_wide_gyr": 3, "bias_wide_p": 9,
    "bias_wide": 1, "bias_rest_age": 1, "bias_back_gyr": 3, "bias_mark_gyr": 3, "bias_mark_age": 1, "quat_gyr": 4, "acc_lp": 9, "acc_filter_dt": 1, "acc_filter_coef": 5,
    "acc_warm_time": 1, "start_time": 1, "acc_warm_n": 1, "acc_warm_mean": 3, "acc_dev2": 1, "acc_tau_now": 1, "rest_gyr_lp": 3, "rest_acc_lp": 3, "rest_time": 1, "rest_dev": 2, "rest_weight": 2,
    "acc_norm_ref": 1, "mag_norm_ref": 1, "mag_dip_ref": 1, "mag_cand_norm": 1, "mag_cand_dip": 1,
    "mag_cand_time": 1, "mag_ok_time": 1, "mag_warm_field": 3, "mag_hard_iron": 3, "mag_hi_scale": 1, "mag_hi_radius": 1, "mag_hi_sums": 15,
    "acc_elapsed": 1, "mag_elapsed": 1, "acc_interval": 1, "mag_interval": 1,
    "last_tilt_rate": 1, "outage_tilt": 1, "relevel_time": 1, "relevel_sum": 3,
}

#: The levelling after a gyroscope outage or saturation (``relevel_step`` of core/src/extended.c):
#: over this missed tilt (rad, 10°) the specific force of the next RELEVEL_WINDOW s (s) is
#: averaged, and a mean tilted further than the angle of RELEVEL_TILT_COS (10°) levels the estimate.
RELEVEL_MIN_ANGLE = 0.17453292519943295
RELEVEL_WINDOW = 0.5
RELEVEL_CAP = 2.0
RELEVEL_TILT_COS = 0.984807753012208


# Per-sample forms of the 3-vector and quaternion operations of core/include/coahrs/quaternion.h,
# written as that header writes them (the vectorised coahrs.quaternion functions give the same values
# but cost ten times more per call on single vectors, and the twin makes a dozen calls per sample).


def _cross(a, b):
    """``a × b`` (``coahrs_vec_cross``)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _qmul(a, b):
    """Hamilton product ``a ⊗ b``, eq. 3 (``coahrs_quat_mul``)."""
    return np.array([
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ])


def _qconj(q):
    """``q̄ = [w, −x, −y, −z]`` (``coahrs_quat_conj``)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _rotate(q, v):
    """``R(q) v = q ⊗ [0, v] ⊗ q̄`` in the Rodrigues form ``t = 2 u × v``, ``v + w t + u × t``
    (``coahrs_quat_rotate``)."""
    u = q[1:]
    t = 2.0 * _cross(u, v)
    return v + q[0] * t + _cross(u, t)


def _tilt_rate(q, omega):
    """The part of ``omega`` (body axes) that tilts the body: its horizontal earth-frame component
    (``tilt_rate`` of core/src/extended.c)."""
    w = _rotate(q, omega)
    return math.sqrt(w[0] * w[0] + w[1] * w[1])


def _norm(v):
    """Euclidean norm of a 3-vector, ``sqrt(v·v)`` (the C ``coahrs_vec_norm``)."""
    return math.sqrt(float(v @ v))


def _vec_normalize(v):
    """``v/‖v‖``, or None when ‖v‖ is zero or not finite (the C ``coahrs_vec_normalize`` failing)."""
    n = _norm(v)
    if not (n > 0.0) or not math.isfinite(n):
        return None
    return v / n


def _quat_normalize_or_keep(q):
    """``(q/‖q‖, True)``, or ``(q, False)`` when ‖q‖ is zero or not finite (``coahrs_quat_normalize``)."""
    n = math.sqrt(float(q @ q))
    if not (n > 0.0) or not math.isfinite(n):
        return q, False
    return q / n, True


def _mount(m, identity, v):
    """Step 1, mounting: ``M v``, skipped when ``M`` is the identity (the C ``mount``: the same
    values, except that a non-finite component does not spread into the others through ``0·inf``)."""
    v = np.asarray(v, dtype=float)
    return v.copy() if identity else m @ v


def _scalar(v):
    """A state scalar from a float or a 1-element array (as ``get_state()`` carries them)."""
    return float(np.asarray(v, dtype=float).reshape(-1)[0])


def lowpass_gain(dt, tau):
    """``1 − exp(−Δt/τ)``: the discrete gain of a first-order low-pass filter, exact for any ``Δt``.

    Extended variant, every first-order filter: the rest detector's rate and accelerometer
    filters (τ = ``rest_filter_tau``), the bias and ``‖g‖`` averages at rest (``bias_rest_tau``) and
    the learned field norm and dip (``mag_ref_tau``); the accelerometer filter is second order
    (:func:`acc_filter_step`).  ``x ← x + k (u − x)`` with this ``k`` is the exact
    zero-order-hold discretisation of ``ẋ = (u − x)/τ``, so the filters do not depend on the rate.
    """
    return 1.0 - math.exp(-dt / tau)


def rotate_inverse(q, v):
    """``R(q)ᵀ v = q̄ ⊗ [0, v] ⊗ q``: earth axes back to body axes (the C ``rotate_inverse``)."""
    return _rotate(_qconj(q), v)


#: The bias filter (bias.c): its variance grows by (0.1 °/s)² per forgetting time (VQF's); a rest
#: measures the bias for a steady state of (0.2 °/s)²; converged within 0.2 °/s. Its start σ₀ is
#: bias_sigma_init and its innovations are clipped to ±bias_max.
_BIAS_DRIFT = 0.0017453292519943296
_BIAS_SIGMA_REST = 0.003490658503988659
_BIAS_SIGMA_CONVERGED = 0.003490658503988659


def _steady_variance(sigma, v):
    """VQF's measurement variance for a steady state of ``sigma²`` under a growth ``v`` per step."""
    s2 = sigma * sigma
    return s2 * s2 / v + s2


def _wide_sigma(p):
    """The bias filter's wide prior (``wide_sigma`` of bias.c): σ = ``bias_max / 2``, a gyro whose
    zero-rate offset is specified at the bound."""
    return 0.5 * p["bias_max"]


def _variance_grow(P, v, s):
    """The bias filter's variance grows by ``v`` per step, up to its prior's ``s²`` (in place)."""
    for i in range(3):
        if P[4 * i] < s * s:
            P[4 * i] += v


def _filter_update(b, P, h, z, w, bmax):
    """One measurement ``z ≈ H b`` (H 2×3 as ``h``, error variance ``w`` per row) of a bias filter
    (``filter_update`` of bias.c): innovations and ``b`` within ±``bmax``; returns the new ``(b, P)``,
    the old ones where a step is not finite."""
    e = [clamp(z[0] - (h[0] * b[0] + h[1] * b[1] + h[2] * b[2]), -bmax, bmax),
         clamp(z[1] - (h[3] * b[0] + h[4] * b[1] + h[5] * b[2]), -bmax, bmax)]
    ph = [0.0] * 6  # P Hᵀ, 3×2
    for i in range(3):
        for j in range(2):
            ph[2 * i + j] = P[3 * i] * h[3 * j] + P[3 * i + 1] * h[3 * j + 1] + P[3 * i + 2] * h[3 * j + 2]
    s00 = h[0] * ph[0] + h[1] * ph[2] + h[2] * ph[4] + w
    s01 = h[0] * ph[1] + h[1] * ph[3] + h[2] * ph[5]
    s11 = h[3] * ph[1] + h[4] * ph[3] + h[5] * ph[5] + w
    det = s00 * s11 - s01 * s01
    if not (det > 0.0 and det <= _REAL_MAX):
        return b, P
    kg = [0.0] * 6
    for i in range(3):
        kg[2 * i] = (ph[2 * i] * s11 - ph[2 * i + 1] * s01) / det
        kg[2 * i + 1] = (ph[2 * i + 1] * s00 - ph[2 * i] * s01) / det
    pn = [P[3 * i + j] - (kg[2 * i] * ph[2 * j] + kg[2 * i + 1] * ph[2 * j + 1]) for i in range(3) for j in range(3)]
    nb = [clamp(b[i] + kg[2 * i] * e[0] + kg[2 * i + 1] * e[1], -bmax, bmax) for i in range(3)]
    if not all(math.isfinite(x) for x in nb + pn):
        return b, P  # a non-finite step changes nothing
    return np.array(nb), pn


def clamp(x, lo, hi):
    """``min(max(x, lo), hi)`` element-wise (the C ``clamp``; the bias bound and the asin argument)."""
    return np.minimum(np.maximum(x, lo), hi) if np.ndim(x) else (lo if x < lo else (hi if x > hi else x))


def dip_angle(acc_ref, m_e, norm):
    """Dip angle (rad, positive below the horizon) of the field ``m_e = R(q) m`` (earth axes).

    Extended variant, magnetic-disturbance check: ``acc_ref`` being *up* in either frame,
    ``sin(dip) = −up·m_e / ‖m‖``; compared with the learned ``mag_dip_ref``.  At the true attitude
    this is the inclination θ of eq. 16.
    """
    return math.asin(clamp(-float(acc_ref @ m_e) / norm, -1.0, 1.0))


def heading_error(frame, m_e):
    """Earth-frame heading error: the half-angle sine about the vertical that turns the horizontal
    part of the field ``m_e = R(q) m`` (earth axes) onto the reference's north; 0 when the field is
    vertical.

    Extended variant, heading: ``m_e = R(q) m``; north is +x in NED and +y in ENU, the vertical is
    z in both (down in NED, up in ENU).  With ψ the field's heading about +z, the rotation that
    takes it onto north is −ψ about +z, whose quaternion vector part is ``[0, 0, −sin(ψ/2)]`` — the
    same half-angle form as the inclination part of :func:`earth_error_quaternion`.
    """
    if frame == "ENU":
        hx = float(m_e[1])   # along north
        hy = -float(m_e[0])  # along west: ENU's +z rotation takes north towards west
    else:
        hx = float(m_e[0])   # along north
        hy = float(m_e[1])   # along east: NED's +z rotation takes north towards east
    if hx * hx + hy * hy <= EPS * float(m_e @ m_e):  # relative: any magnetometer unit
        return 0.0
    psi = math.atan2(hy, hx)
    return -math.sin(0.5 * psi)


def set_heading(frame, q, mag):
    """The attitude ``q`` (unit) turned about the earth vertical so that the horizontal part of the
    field ``mag`` (body axes) points north: ``r ⊗ q`` with ``r = [cos(ψ/2), 0, 0, −sin(ψ/2)]`` the
    whole rotation of :func:`heading_error`; the tilt is unchanged. Used where the heading is not
    known (``heading_pending``: a start from gravity alone; extended: a gyro saturation)."""
    e = heading_error(frame, _rotate(q, mag))
    return quat_normalize(quat_mul(np.array([math.sqrt(1.0 - e * e), 0.0, 0.0, e]), q))


def earth_error_quaternion(q, q_m):
    """Eq. 12 written in the earth frame: ``q_e = q_m ⊗ q̄``, shortest rotation (``w ≥ 0``).

    Extended variant, inclination: ``q_m`` comes from the LMA on the accelerometer alone, so only
    the horizontal components ``q_e,x``, ``q_e,y`` (earth axes) are kept; the vertical one is second
    order for a pure tilt and the magnetometer alone speaks about heading (:func:`heading_error`).
    """
    q_e = _qmul(q_m, _qconj(q))
    return -q_e if q_e[0] < 0.0 else q_e


def earth_correction_quaternions(e, k_sat, k_lin, boundary_layer, dt, head_scale):
    """Eqs. 9–11 and 13 on the earth-frame error ``e = [incl_x, incl_y, heading]``; ``dt`` is a scalar
    or one interval per component (the accelerometer's for inclination, the magnetometer's for heading).

    ``χ2 = [1, k_lin Δt ⊙ e]`` (gains per earth axis: inclination, inclination, heading, each
    ``k Δt`` capped at 1 against overshoot at low rates).  The switching term ``χ1`` takes eq. 13 on
    the inclination error as one horizontal vector, ``k1 Δt · e_h / max(‖e_h‖, ρ')`` (its norm
    clipped, not each axis, so that a heading change, which turns ``e_h`` about the vertical, turns
    the correction with it and the magnetometer cannot move the tilt), and on the heading error as
    ``k3 Δt · sat(e_3/ρ')``; the boundary layer ``ρ' = max(ρ, k Δt)`` is at least one sample's
    switching step, so that inside it the correction does not exceed the error (no chattering at
    the sampling rate).  The heading components of both are scaled by ``head_scale``
    (``mag_disturbed_gain`` while the field is disturbed, else 1); forced normalisation.  Applied
    from the left, where an earth-frame error lives: ``q ← δ_K2 ⊗ δ_K1 ⊗ q``.  Returns
    ``(δ_K1, δ_K2)``; the ``SATURATED`` flag is the caller's (``‖e_h‖ > ρ`` or ``|e_3| > ρ``).
    """
    k1 = np.clip(np.asarray(k_sat, dtype=float) * dt, 0.0, 1.0)
    rho = np.where(k1 > boundary_layer, k1, boundary_layer)
    chi2 = np.concatenate([[1.0], np.clip(np.asarray(k_lin) * dt, 0.0, 1.0) * e])
    e_incl = math.sqrt(e[0] * e[0] + e[1] * e[1])
    scale = k1[0] / e_incl if e_incl > rho[0] else k1[0] / rho[0]
    chi1 = np.array([1.0, scale * e[0], scale * e[1], k1[2] * saturation(e[2] / rho[2])])
    chi1[3] *= head_scale
    chi2[3] *= head_scale
    return quat_normalize(chi1), quat_normalize(chi2)


#: How much longer than its previous interval a sensor's interval may stand for (jitter, one missed
#: sample); the accelerometer filter keeps its state within the same factor.  C: COAHRS_INTERVAL_GROWTH.
INTERVAL_GROWTH = 2.5
#: The accelerometer filter's departure from gravity is averaged over this time (s), and a new time
#: constant within this fraction of the coefficients' keeps them.  C: ACC_CLEAN_AVERAGE, ACC_TAU_STEP.
ACC_CLEAN_AVERAGE = 1.0
ACC_TAU_STEP = 0.01


def sensor_step(elapsed, interval, have, dt) -> tuple[float, float, float]:
    """One row for one sensor: ``(Δt_s, elapsed, interval)``, the interval its sample stands for and
    its state for the next row.  The time since the sensor's previous sample, ``elapsed + Δt``, held
    finite (at the largest double: an infinite interval would make ``k·Δt`` of a zero gain NaN);
    after missed rows at most ``INTERVAL_GROWTH`` times the previous ``interval`` (0: none yet) and
    never less than ``Δt``: the first sample after an outage stands for about one interval, not for
    the outage.  C: ``sensor_step`` and ``sensor_interval`` (steps.h)."""
    t = min(elapsed + dt, _REAL_MAX)
    w = t
    if elapsed > 0.0 and interval > 0.0:
        w = min(t, max(INTERVAL_GROWTH * interval, dt))
    if have:
        return w, 0.0, w
    return w, t, interval


def butterworth_coeffs(tau, dt) -> np.ndarray:
    """Second-order Butterworth low-pass by the bilinear transform, corner frequency
    ``f_c = √2/(2πτ)`` (so that the non-oscillating part of its step response has time constant τ),
    from this sample's ``Δt``: with ``c = tan(π f_c Δt)`` and ``d = c² + √2 c + 1``,
    ``b = [c², 2c², c²]/d``, ``a = [2(c² − 1), 1 − √2 c + c²]/d``.

    Extended variant, accelerometer filter (τ = ``acc_filter_tau``).  Returns the C
    ``acc_filter_coef``, ``[b0, b1, b2, a1, a2]``.  ``π f_c Δt`` is computed as ``(√2/2)·Δt/τ``
    (``f_c`` alone overflows for a subnormal τ); a ``Δt`` of 2τ or more (where the filter is
    bypassed) gives the coefficients of 2τ: finite for any ``Δt``.
    """
    sqrt2 = 1.4142135623730951
    cc = math.tan(0.5 * sqrt2 * (dt / tau if dt < 2.0 * tau else 2.0))
    d = cc * cc + sqrt2 * cc + 1.0
    b0 = cc * cc / d
    return np.array([b0, 2.0 * b0, b0, 2.0 * (cc * cc - 1.0) / d, (1.0 - sqrt2 * cc + cc * cc) / d])


def acc_filter_step(coef, x, z):
    """One sample of the accelerometer's Butterworth filter (:func:`butterworth_coeffs`), the
    transposed direct form II ``y = b0 x + z1``, ``z1 ← b1 x − a1 y + z2``, ``z2 ← b2 x − a2 y``
    written about the previous output ``m``: with ``e1 = z1 − (1 − b0) m``, ``e2 = z2 − (b2 − a2) m``
    (zero when steady), ``y = m + b0 (x − m) + e1``, ``e1 ← b1 (x − y) + e2 + (b2 − a2)(m − y)``,
    ``e2 ← b2 (x − y)``, ``m ← y`` — the same filter, which in single precision does not lose
    ε·g a sample to the sums of the direct form (docs/algorithm.md).

    ``z`` is the C ``acc_lp``: ``e1`` of the three axes, then ``e2``, then ``m``.  Returns ``(y, z)``.
    """
    e1, e2, m = z[:3], z[3:6], z[6:]
    y = m + coef[0] * (x - m) + e1
    new_e1 = coef[1] * (x - y) + e2 + (coef[2] - coef[4]) * (m - y)
    new_e2 = coef[2] * (x - y)
    return y, np.concatenate([new_e1, new_e2, y])


def acc_filter_init(x):
    """The states of :func:`acc_filter_step` for a steady input ``x`` (output ``x`` from the first
    sample on): ``e1 = e2 = 0``, ``m = x``.  Extended variant, initialisation."""
    return np.concatenate([np.zeros(6), np.asarray(x, dtype=float)])


def acc_filter_level(coef, z):
    """The level the filter holds (its output if the input stayed there): ``m + e1/(1 − b0)``."""
    return z[6:] + z[:3] / (1.0 - coef[0])


class ExtendedReferenceObserver:
    """Sample-by-sample twin of the C extended variant (``coahrs_update_extended``, ``init_extended``).

    ``params`` is the dict of C ``CoahrsParams`` field names returned by
    ``coahrs._core.default_params("extended")`` (or ``Observer.params``), so one dict configures
    both: ``frame`` (0/"NED" or 1/"ENU"), ``k_sat``/``k_lin`` (3 earth-axis gains: inclination,
    inclination, heading; or one scalar), ``mount_*`` (9 values row-major or 3×3), the switches as
    bools or 0/1.  None takes those defaults.  The ranges are those of ``coahrs_params_check``; they
    are not checked again here.

    The state is held in attributes with the C ``CoahrsState`` names (``quat``, ``gyr_bias``,
    ``quat_gyr``, ``acc_lp``, ``rest_gyr_lp``, ``rest_acc_lp``, ``rest_time``, ``acc_norm_ref``,
    ``mag_norm_ref``, ``mag_dip_ref``, ``mag_cand_*``, ``mag_ok_time``, ``last_error``,
    ``last_flags``...); :meth:`get_state` / :meth:`set_state` use the dict of
    ``coahrs._core.Observer.get_state()``, so a C state can be continued here and vice versa.
    """

    def __init__(self, params: dict | None = None, quat0=None):
        if params is None:
            from . import _core

            params = _core.default_params("extended")
        unknown = sorted(set(params) - set(_PARAM_FIELDS))
        missing = sorted(set(_PARAM_FIELDS) - set(params) - {"variant"})
        if unknown or missing:
            raise ValueError(f"params must have the CoahrsParams fields; unknown {unknown}, missing {missing}")
        if int(params.get("variant", 1)) != 1:
            raise ValueError("ExtendedReferenceObserver runs the extended variant (variant=1); "
                             "use ReferenceObserver for the paper variant")
        p = {}
        for name in _PARAM_FIELDS:
            if name == "variant":
                continue
            v = params[name]
            if name == "frame":
                p[name] = {0: "NED", 1: "ENU"}[v] if not isinstance(v, str) else v.upper()
            elif name in ("k_sat", "k_lin"):
                p[name] = np.broadcast_to(np.asarray(v, dtype=float), (3,)).copy()
            elif name.startswith("mount_"):
                p[name] = np.asarray(v, dtype=float).reshape(3, 3)
            elif name in _SWITCH_FIELDS:
                p[name] = bool(v)
            elif name == "lma_iterations":
                p[name] = int(v)
            else:
                p[name] = float(v)
        if p["frame"] not in ("NED", "ENU"):
            raise ValueError(f"frame must be 0/'NED' or 1/'ENU', got {params['frame']!r}")
        self.p = p
        # Derived coefficients (the C CoahrsCoeffs, set by coahrs_observer_set_params).
        self.acc_ref, self.mag_ref_fixed = reference_vectors(p["frame"], p["mag_inclination"])
        self.mount_identity = {name: bool(np.array_equal(p[name], np.eye(3)))
                               for name in ("mount_gyr", "mount_acc", "mount_mag")}
        self.reset(quat0)

    # -- state -----------------------------------------------------------------------------------
    def reset(self, quat0=None):
        """``coahrs_observer_reset``: the attitude ``quat0`` (normalised) or none yet, and the
        extended state at its start values (no bias, no rest, ``‖g‖`` and the field unknown,
        ``mag_dip_ref`` = ``mag_inclination``, no disturbance seen: ``mag_ok_time`` = 1e30)."""
        q = np.array([1.0, 0.0, 0.0, 0.0])
        if quat0 is not None:
            q, ok = _quat_normalize_or_keep(np.asarray(quat0, dtype=float).copy())
            if not ok:
                raise ValueError("quat0 must be a non-zero finite quaternion [w, x, y, z]")
        self.quat = q.copy()
        self.initialised = quat0 is not None
        self.mag_ref_set = not self.p["mag_inclination_from_data"]
        self.mag_ref = self.mag_ref_fixed.copy() if self.mag_ref_set else np.zeros(3)
        self.heading_pending = False  # an explicit attitude's heading is the caller's
        self.last_error = np.zeros(3)
        self.last_flags = 0
        self.gyr_bias = np.zeros(3)
        # the bias's Kalman filter in motion: covariance, the low-passed R and R b̂ (two states each,
        # from zero)
        s0 = self.p["bias_sigma_init"]
        self.bias_p = [s0 * s0 if i % 4 == 0 else 0.0 for i in range(9)]
        self.bias_rest_age = 1e30  # since the bias was last averaged at a rest (s)
        # a rest's end takes back what its last samples taught (bias_rest_mark, bias_rest_end)
        self.bias_back_gyr = np.zeros(3)
        self.bias_mark_gyr = np.zeros(3)
        self.bias_mark_age = 0.0
        self.bias_filter_restart()
        # until the first rest, the same filter from the wide prior bias_max / 2 (bias_filter_step)
        sw = _wide_sigma(self.p)
        self.bias_wide_gyr = np.zeros(3)
        self.bias_wide_p = [sw * sw if i % 4 == 0 else 0.0 for i in range(9)]
        self.bias_wide = 1.0 if s0 < sw else 0.0
        self.bias_rested = 0.0  # 1 after the first rest: the bias learned, the warm-up gains off
        self.rest_gyr_lp = np.zeros(3)
        self.rest_acc_lp = np.zeros(3)
        self.quat_gyr = q.copy()
        self.acc_lp = np.zeros(9)
        self.acc_filter_dt = 0.0
        self.acc_filter_coef = np.zeros(5)
        self.acc_warm_time = 1e30  # an explicit attitude needs no warm-up
        self.acc_dev2 = -1.0  # the time constant that follows the data (adapt_acc_filter): none measured yet
        self.acc_tau_now = 0.0
        # but its heading is a start: in 9D it is replaced by the first field used, then by their
        # running mean, as after a start from data (the clock counts the fields used)
        self.start_time = 0.0 if self.initialised else 1e30
        self.acc_warm_n = 0.0
        self.acc_warm_mean = np.zeros(3)
        self.mag_warm_field = np.zeros(3)
        self.rest_time = 0.0
        self.rest_dev = np.zeros(2)
        self.rest_weight = np.zeros(2)  # the share of each filter's memory in the current quiet stretch
        self.acc_norm_ref = 0.0
        self.mag_norm_ref = 0.0
        self.mag_dip_ref = self.p["mag_inclination"]
        self.mag_cand_norm = 0.0
        self.mag_cand_dip = 0.0
        self.mag_cand_time = 0.0
        self.mag_ok_time = 1e30  # no disturbance seen yet
        self.mag_hard_iron = np.zeros(3)
        self.mag_hi_scale = 0.0
        self.mag_hi_radius = 0.0
        self.mag_hi_sums = np.zeros(15)
        self.acc_elapsed = 0.0
        self.mag_elapsed = 0.0
        self.acc_interval = 0.0
        self.mag_interval = 0.0
        self.last_tilt_rate = 0.0    # the horizontal earth-frame part of ω − b̂, last usable gyroscope
        self.outage_tilt = 0.0       # the tilt missed since then (or integrated from clipped rates)
        self.relevel_time = 0.0      # the levelling's window after it: time averaged so far
        self.relevel_sum = np.zeros(3)  # Σ R(q) f̂ dt (earth axes)

    def get_state(self) -> dict:
        """The state as ``coahrs._core.Observer.get_state()`` returns it (scalars as 1-element arrays)."""
        d = {}
        for name, n in EXTENDED_STATE_FIELDS.items():
            v = getattr(self, name)
            if n is None:
                d[name] = int(v) if name == "last_flags" else bool(v)
            else:
                d[name] = np.array(v, dtype=float).reshape(n)
        return d

    def set_state(self, state: dict):
        """Take a state dict from :meth:`get_state` or from the C ``Observer.get_state()``;
        fields left out keep their values (as the C ``set_state``)."""
        for name, v in state.items():
            if name not in EXTENDED_STATE_FIELDS:
                raise ValueError(f"unknown state key {name!r}")
            n = EXTENDED_STATE_FIELDS[name]
            if n is None:
                setattr(self, name, int(v) if name == "last_flags" else bool(v))
            elif n == 1:
                setattr(self, name, _scalar(v))
            else:
                setattr(self, name, np.array(v, dtype=float).reshape(n))

    @property
    def flags(self) -> int:
        """Flags of the last sample (the C ``last_flags``)."""
        return self.last_flags

    # -- the algorithm ---------------------------------------------------------------------------
    def init_extended(self, acc, acc_norm, f_b, mag, mag_norm, h_b, dt):
        """Initialisation (docs/algorithm.md, per-sample step 2, and "Extended variant"): the
        closed-form attitude of the first usable sample, and the extended state started from it.

        With a field: its dip (``sin = −f̂·ĥ``) becomes ``mag_dip_ref`` (when learned from data) and
        its norm ``mag_norm_ref``; the TRIAD attitude uses the reference field of that dip (eq. 16).
        The gyro-integrated frame starts at the attitude, the accelerometer filter (when on) in its
        steady state for this specific force in that frame (:func:`acc_filter_init`), the rest
        filters afresh from the next sample; ``‖g‖`` at ``‖acc‖`` where unknown.

        The warm-up starts here (its clock ``acc_warm_time`` at this sample's step, the mean
        ``acc_warm_mean`` of the specific force in the gyro frame at this sample): for the first
        ``acc_filter_tau`` the filter holds that running mean (:meth:`filter_acc`), a field learned
        here (not one kept over a gap) its dip from the means (:meth:`check_field`,
        ``mag_warm_field``), and the heading gain is at least ``1/acc_warm_time`` (the running
        mean of the headings since the start). Not after a gap (``‖g‖`` already known): the bias
        and the field are learned, and in motion the running mean of a few samples tilted the
        estimate more than the one-sample start.
        """
        p = self.p
        relearn = self.mag_norm_ref <= 0.0  # after a gap the learned field and |g| are kept
        again = self.acc_norm_ref > 0.0     # |g| known: an initialisation after a gap
        if mag is not None:
            if p["mag_inclination_from_data"] and relearn:
                self.mag_dip_ref = math.asin(clamp(-float(f_b @ h_b), -1.0, 1.0))
            if relearn:
                self.mag_norm_ref = mag_norm
            mag_dir = reference_vectors(p["frame"], self.mag_dip_ref)[1]
            self.quat = attitude_from_vectors(f_b, h_b, self.acc_ref, mag_dir)
        else:
            self.quat = attitude_from_vectors(f_b, None, self.acc_ref, self.mag_ref_fixed)
        self.heading_pending = mag is None  # gravity alone: the heading is arbitrary
        self.outage_tilt = 0.0
        self.relevel_window_clear()
        self.start_acc_filter(self.quat, acc, dt)
        if again:
            self.acc_warm_time = 1e30  # no warm-up after a gap (as coahrs_update_extended)
        self.start_time = self.acc_warm_time
        self.mag_warm_field = np.zeros(3)
        if mag is not None and relearn and p["acc_filter_tau"] > 0.0:
            self.mag_warm_field = _rotate(self.quat, h_b)
        self.rest_weight = np.zeros(2)  # the rest detector's filters start afresh at the next sample
        if self.acc_norm_ref <= 0.0:
            self.acc_norm_ref = acc_norm
        self.initialised = True

    def start_acc_filter(self, q, acc, dt):
        """``start_acc_filter`` of extended.c (``coahrs_acc_filter_start``): the gyro frame at ``q``,
        the filter steady at this sample's specific force there, the warm-up's mean at it (its clock
        at one step); and the bias filter's low-passes that model it from zero
        (:meth:`bias_filter_restart`)."""
        self.quat_gyr = q.copy()
        a_i = _rotate(self.quat_gyr, acc)
        self.acc_warm_time = dt if dt > 0.0 else 0.01  # the first sample is the first of the means
        self.acc_warm_n = 1.0
        self.acc_warm_mean = a_i.copy()
        if self.p["acc_filter_tau"] > 0.0:
            self.acc_filter_dt = dt if dt > 0.0 else 0.01
            self.acc_filter_coef = butterworth_coeffs(self.p["acc_filter_tau"], self.acc_filter_dt)
            self.acc_lp = acc_filter_init(a_i)
            self.acc_tau_now = self.p["acc_filter_tau"]
        self.acc_dev2 = -1.0
        self.bias_filter_restart()

    def restart_acc_filter(self, q, up_n, dt):
        """``restart_acc_filter`` of extended.c, after a levelling's window: :meth:`start_acc_filter`
        steady at the specific force ``g_ref·up_n`` (earth axes) seen from ``q``, no warm-up."""
        self.start_acc_filter(q, rotate_inverse(q, up_n * self.acc_norm_ref), dt)
        self.acc_warm_time = 1e30

    def explicit_start_warming(self):
        """``explicit_start_warming``: over the first ``acc_filter_tau`` of fields used after an
        explicit start (its accelerometer filter has no warm-up, ``acc_warm_time`` = 1e30)."""
        return self.start_time < self.p["acc_filter_tau"] and self.acc_warm_time >= 1e30

    def relevel_window_clear(self):
        """``relevel_window_clear``: the levelling's window starts afresh."""
        self.relevel_time = 0.0
        self.relevel_sum = np.zeros(3)

    def relevel(self, q, acc, f_b, have_acc, dt_acc, dt):
        """``relevel_step``: the levelling's window after a gyroscope outage or saturation; at its
        end a mean specific force tilted over 10° from up levels ``q`` by the shortest rotation,
        and the accelerometer filter starts again there. Returns ``(q, levelled)``."""
        if have_acc:
            self.relevel_sum = self.relevel_sum + _rotate(q, f_b) * dt_acc
        self.relevel_time += dt
        levelled = False
        if self.relevel_time < RELEVEL_WINDOW or not have_acc:
            return q, levelled
        m = _vec_normalize(self.relevel_sum)
        up = self.acc_ref
        if m is not None and float(m @ up) >= RELEVEL_TILT_COS:
            # not levelled, but the filter, whose frame missed the outage's rotation too, starts
            # again at the window's mean specific force
            self.restart_acc_filter(q, m, dt)
        elif m is not None:
            # towards up about m × up, by the mean's tilt but no more than the outage can have caused
            angle = min(math.acos(max(float(m @ up), -1.0)), RELEVEL_CAP * self.outage_tilt)
            axis = _vec_normalize(_cross(m, up))
            if axis is None:  # upside down: about a horizontal axis (up is ±z)
                axis = np.array([1.0, 0.0, 0.0])
            qc = np.concatenate([[math.cos(0.5 * angle)], math.sin(0.5 * angle) * axis])
            qn, ok = _quat_normalize_or_keep(_qmul(qc, q))
            if ok:
                q = qn
                # steady at gravity seen from the levelled attitude (not this sample's specific force)
                self.restart_acc_filter(q, up, dt)
                levelled = True
        self.outage_tilt = 0.0
        self.relevel_window_clear()
        return q, levelled

    def predict(self, q, gyr, dt):
        """Eq. 1 over one sample (zero-order hold) with the bias-corrected rate ``ω = gyr − b``:
        ``q⁻ = q ⊗ exp(½ ω Δt)``; the gyro-only frame ``quat_gyr`` turns by the same increment.

        Returns ``(q⁻, ω, have_gyr)``; ``have_gyr`` is False (and ``q`` unchanged) when the increment
        overflows (a finite but astronomically large ``ω Δt``).
        """
        omega = gyr - self.gyr_bias
        with np.errstate(over="ignore", invalid="ignore"):  # an overflowing ω·dt is detected below
            dq = quat_from_rotvec(omega * dt)
        if not np.all(np.isfinite(dq)):
            return q, omega, False
        self.quat_gyr, _ = _quat_normalize_or_keep(_qmul(self.quat_gyr, dq))
        return _qmul(q, dq), omega, True

    def detect_rest(self, gyr, acc, dt, dt_acc):
        """Rest detection: rate and accelerometer both quiet for ``rest_min_time`` (to half a step).
        Quiet means close to their own low-passed values (τ = ``rest_filter_tau``; the filters
        remember only the current quiet stretch: ``rest_weight``, :meth:`restart_rest`), measured as the low-passed squared
        deviation (same τ: one noisy sample does not end a rest, and the test does not depend on the
        sampling rate) — the rate's RMS within ``rest_gyr_th``, the accelerometer's within
        ``rest_acc_th·‖g‖`` — and a low-passed rate below ``rest_gyr_th``; on this sample too
        (``rest_time > 0``).  The gyroscope's filters step with each gyro sample (``dt``), the
        accelerometer's with each of its own (``dt_acc``; ``acc`` None: its deviation is held).
        Returns ``at_rest``."""
        p = self.p
        k_g = lowpass_gain(dt, p["rest_filter_tau"])
        k_a = lowpass_gain(dt_acc, p["rest_filter_tau"])
        saved = (self.rest_gyr_lp, self.rest_acc_lp, self.rest_dev)
        # Each filter's gain k / w, w its weight since the quiet stretch began (w ← w + k (1 − w)): the
        # mean of the stretch's samples until they fill the filter's memory, so that motion before
        # the stretch is not remembered (after a turn at 90 °/s that took 4 s to forget).
        weight = self.rest_weight.copy()
        weight[0] += k_g * (1.0 - weight[0])
        g = k_g / weight[0] if weight[0] > 0.0 else 0.0
        self.rest_gyr_lp = self.rest_gyr_lp + g * (gyr - self.rest_gyr_lp)
        dev_g = gyr - self.rest_gyr_lp
        # Mean squared deviations over the same τ: one noisy sample does not end a rest.
        rest_dev = self.rest_dev.copy()
        rest_dev[0] = rest_dev[0] + g * (float(dev_g @ dev_g) - rest_dev[0])
        if acc is not None:
            weight[1] += k_a * (1.0 - weight[1])
            g = k_a / weight[1] if weight[1] > 0.0 else 0.0
            self.rest_acc_lp = self.rest_acc_lp + g * (acc - self.rest_acc_lp)
            dev_a = acc - self.rest_acc_lp
            rest_dev[1] = rest_dev[1] + g * (float(dev_a @ dev_a) - rest_dev[1])
        self.rest_dev = rest_dev
        self.rest_weight = weight
        finite = (np.all(np.isfinite(self.rest_dev)) and np.all(np.isfinite(self.rest_gyr_lp))
                  and np.all(np.isfinite(self.rest_acc_lp)))
        if not finite:
            # A reading so large that its square overflows: not rest; the filters keep their values.
            self.rest_gyr_lp, self.rest_acc_lp, self.rest_dev = saved
        th_a = p["rest_acc_th"] * self.acc_norm_ref
        # Or within rest_gyr_th + margin of the bias estimate (a consumer gyro's bias above
        # rest_gyr_th), the margin until the first rest two of the filter's standard deviations (at
        # most bias_max), 0 after it.
        margin = 0.0
        if p["bias_sigma_motion"] > 0.0 and p["bias_in_motion"] and self.bias_rested == 0.0:
            margin = 2.0 * math.sqrt(self.bias_variance_max())
            margin = margin if margin < p["bias_max"] else p["bias_max"]
        small = _norm(self.rest_gyr_lp) < p["rest_gyr_th"]
        if not small:
            th_b = p["rest_gyr_th"] + margin
            d = self.rest_gyr_lp - self.gyr_bias
            small = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < th_b * th_b
        if finite and self.rest_dev[0] < p["rest_gyr_th"] ** 2 and small and self.rest_dev[1] < th_a * th_a:
            self.rest_time += dt
        else:
            self.restart_rest()
        # Held for rest_min_time to half a step: the sample that completes it, whichever way the sum
        # of the steps rounds (coahrs_rest_update).
        return self.rest_time > 0.0 and self.rest_time + 0.5 * dt >= p["rest_min_time"]

    def restart_rest(self):
        """Not quiet: the rest's time, the filters' weights and the deviations start again, so the
        next sample begins a new quiet stretch (``coahrs_rest_update``)."""
        self.rest_time = 0.0
        self.rest_weight = np.zeros(2)
        self.rest_dev = np.zeros(2)

    def learn_at_rest(self, acc_norm, dt, dt_acc, gyr_saturated=False):
        """At rest the specific force is g and the rate is the bias: ``‖g‖`` (``acc_norm_ref``) follows
        ``‖acc‖`` (when there is one, over ``dt_acc``) and, with ``bias_at_rest``, the bias follows the
        rest detector's low-passed rate (over ``dt``), both with τ = ``bias_rest_tau`` (the bias's,
        the running mean's from the rest's start while that weighs more); each bias component
        bounded by ``bias_max``; no bias from a saturated gyro sample."""
        p = self.p
        if acc_norm is not None:
            self.acc_norm_ref += lowpass_gain(dt_acc, p["bias_rest_tau"]) * (acc_norm - self.acc_norm_ref)
        if p["bias_at_rest"] and not gyr_saturated:
            first = self.bias_rest_age != 0.0  # the rest's first sample
            # the running mean from the rest's start, until bias_rest_tau's average weighs more
            k = lowpass_gain(dt, p["bias_rest_tau"])
            # at most 1: the timer completes rest_min_time to half a step (detect_rest)
            k_mean = dt / (self.rest_time - p["rest_min_time"] + dt)
            if k_mean > 1.0:
                k_mean = 1.0
            if k_mean > k:
                k = k_mean
            self.gyr_bias = clamp(self.gyr_bias + k * (self.rest_gyr_lp - self.gyr_bias), -p["bias_max"],
                                  p["bias_max"])
            self.bias_rest_age = 0.0
            self.bias_rest_mark(first, 0.5 * p["rest_filter_tau"], dt)
            self.bias_wide = 0.0  # the bias measured: the prior no longer matters
            if p["bias_sigma_motion"] > 0.0 and dt > 0.0 and dt <= _REAL_MAX:
                self.rest_variance_step(_steady_variance(_BIAS_SIGMA_REST,
                                                         _BIAS_DRIFT * _BIAS_DRIFT * dt / p["bias_forgetting_time"]))

    def bias_rest_mark(self, first, period, dt):
        """At each rest sample, after it is averaged: the bias marked every ``period`` s (the rest's
        first sample's as both marks), so that ``bias_back_gyr`` is the bias one to two periods ago,
        never the one from before the rest (``coahrs_bias_rest_mark``)."""
        if first:
            self.bias_back_gyr = self.gyr_bias.copy()
            self.bias_mark_gyr = self.gyr_bias.copy()
            self.bias_mark_age = 0.0
        if dt > 0.0 and dt <= _REAL_MAX:
            self.bias_mark_age += dt
        if self.bias_mark_age >= period:
            self.bias_back_gyr = self.bias_mark_gyr
            self.bias_mark_gyr = self.gyr_bias.copy()
            self.bias_mark_age = 0.0

    def bias_rest_end(self):
        """The first sample after a rest: its last samples were a movement's slow start, which the
        detector's low-passes see only later; the bias goes back to ``bias_back_gyr``."""
        self.gyr_bias = self.bias_back_gyr.copy()

    def rest_variance_step(self, w):
        """``P ← P − P (P + w I)⁻¹ P``: a rest measures the bias directly, for the filter's variance
        (``rest_variance_step`` of bias.c, the inverse by cofactors); a non-finite result changes
        nothing."""
        P = self.bias_p
        s = [P[i] + w if i % 4 == 0 else P[i] for i in range(9)]
        c = [s[4] * s[8] - s[5] * s[7], s[2] * s[7] - s[1] * s[8], s[1] * s[5] - s[2] * s[4],
             s[5] * s[6] - s[3] * s[8], s[0] * s[8] - s[2] * s[6], s[2] * s[3] - s[0] * s[5],
             s[3] * s[7] - s[4] * s[6], s[1] * s[6] - s[0] * s[7], s[0] * s[4] - s[1] * s[3]]
        det = s[0] * c[0] + s[1] * c[3] + s[2] * c[6]
        if not (det > 0.0 and det <= _REAL_MAX):
            return
        kp = [(P[3 * i] * c[j] + P[3 * i + 1] * c[3 + j] + P[3 * i + 2] * c[6 + j]) / det
              for i in range(3) for j in range(3)]
        pn = [P[3 * i + j] - (kp[3 * i] * P[j] + kp[3 * i + 1] * P[3 + j] + kp[3 * i + 2] * P[6 + j])
              for i in range(3) for j in range(3)]
        if all(math.isfinite(x) for x in pn):
            self.bias_p = pn

    def bias_variance_max(self):
        """``coahrs_bias_variance_max``: the largest of the filter's variances on the body axes (and of
        the wide prior's filter's while it runs)."""
        def diagonal_max(v):
            return (v[0] if v[0] > v[8] else v[8]) if v[0] > v[4] else (v[4] if v[4] > v[8] else v[8])
        v = diagonal_max(self.bias_p)
        if self.bias_wide != 0.0:
            vw = diagonal_max(self.bias_wide_p)
            return vw if vw > v else v
        return v

    def bias_converged(self):
        """``coahrs_bias_converged``: averaged at a rest less than ``bias_forgetting_time`` ago, or the
        filter's σ at most 0.2 °/s on every body axis (``FLAG_BIAS_CONVERGED``)."""
        p = self.p
        return self.bias_rest_age <= p["bias_forgetting_time"] or (
            p["bias_sigma_motion"] > 0.0 and self.bias_variance_max() <= _BIAS_SIGMA_CONVERGED * _BIAS_SIGMA_CONVERGED)

    def acc_disturbed(self, acc_norm, omega, have_gyr):
        """Accelerometer rejection (``acc_rejection``): ``| ‖a‖/‖g‖ − 1 | > acc_rejection_norm`` or
        ``‖ω‖ > acc_rejection_gyr``."""
        p = self.p
        rel = acc_norm / self.acc_norm_ref - 1.0
        return abs(rel) > p["acc_rejection_norm"] or (have_gyr and _norm(omega) > p["acc_rejection_gyr"])

    def filter_acc(self, acc, dt):
        """Accelerometer filter: the specific force in the gyro-integrated frame ``quat_gyr``, where
        the body's accelerations integrate to velocity changes and average out while gravity stays
        put, low-passed there (:func:`acc_filter_step`, τ = ``acc_filter_tau``) and taken back to body
        axes through the same frame, so it carries no lag with respect to the motion.  Returns the
        unit direction, or None."""
        a_i = _rotate(self.quat_gyr, acc)
        tau = self.p["acc_filter_tau"]
        if self.acc_warm_time < tau:
            # Warm-up: the running mean of the samples so far, the filter held steady at it.
            n = self.acc_warm_n + 1.0
            with np.errstate(over="ignore", invalid="ignore"):
                mean = self.acc_warm_mean + (a_i - self.acc_warm_mean) / n
            if np.all(np.isfinite(mean)):  # else a sample so large that the mean overflows: left out
                self.acc_warm_n = n
                self.acc_warm_mean = mean
            self.acc_lp = acc_filter_init(self.acc_warm_mean)
            return _vec_normalize(rotate_inverse(self.quat_gyr, self.acc_warm_mean))
        if not self.explicit_start_warming():  # not over an explicit start's warm-up
            self.adapt_acc_filter(a_i, dt)
        # Coefficients for this step, computed again when the step changes. Jitter and a missing
        # sample or two (within a factor 2.5) keep the states; a larger change re-seeds them, steady, at the level the filter
        # holds, z0/(1 − b0).
        if dt != self.acc_filter_dt:
            jitter = dt <= INTERVAL_GROWTH * self.acc_filter_dt and dt >= self.acc_filter_dt / INTERVAL_GROWTH
            # never seeded (started from an explicit attitude): from this sample
            level = acc_filter_level(self.acc_filter_coef, self.acc_lp) if self.acc_filter_dt > 0.0 else a_i
            if not self.acc_tau_now > 0.0:
                self.acc_tau_now = tau
            self.acc_filter_coef = butterworth_coeffs(self.acc_tau_now, dt)
            self.acc_filter_dt = dt
            if not jitter:
                self.acc_lp = acc_filter_init(level)
        if dt >= 2.0 * tau:
            # Beyond the bilinear transform's useful range: nothing to filter; wait at this sample.
            self.acc_lp = acc_filter_init(a_i)
            a_f = a_i
        else:
            a_f, self.acc_lp = acc_filter_step(self.acc_filter_coef, a_i, self.acc_lp)
        return _vec_normalize(rotate_inverse(self.quat_gyr, a_f))

    def adapt_acc_filter(self, a_i, dt):
        """``coahrs_acc_filter_adapt`` (acc_filter.c), once the filter runs: the time constant for this
        sample.  ``d² = ‖a_I − ā_I‖² / g²`` (``a_i`` this sample in the filter's frame, ``ā_I`` the
        filter's last output) averaged over about 1 s into ``acc_dev2``, and
        ``τ = τ_clean + (τ − τ_clean) min(1, √D / acc_clean_tol)``: the accelerometer's noise alone
        (rotation without acceleration) gives the short ``acc_filter_tau_clean``, an acceleration
        (which departs from gravity in direction as well as norm) the full ``acc_filter_tau``.  A new
        τ within 1 % of the coefficients' keeps them, except at the two ends."""
        p = self.p
        tau, tau_clean, g = p["acc_filter_tau"], p["acc_filter_tau_clean"], self.acc_norm_ref
        if not (tau_clean > 0.0 and tau_clean < tau and g > 0.0 and self.acc_filter_dt > 0.0 and dt > 0.0):
            return
        d2 = 0.0
        for i in range(3):
            d = (a_i[i] - self.acc_lp[6 + i]) / g
            d2 += d * d
        if not d2 <= _REAL_MAX:
            return  # a non-finite or overflowing sample is left out, as the filter leaves it out
        if self.acc_dev2 < 0.0:
            self.acc_dev2 = p["acc_clean_tol"] * p["acc_clean_tol"]  # the first measured: from the tolerance on
        k = dt / ACC_CLEAN_AVERAGE if dt < ACC_CLEAN_AVERAGE else 1.0
        self.acc_dev2 += k * (d2 - self.acc_dev2)
        x = math.sqrt(self.acc_dev2) / p["acc_clean_tol"]
        t = tau_clean + (tau - tau_clean) * x if x < 1.0 else tau
        if t != self.acc_tau_now and (t == tau or t == tau_clean
                                      or abs(t - self.acc_tau_now) > ACC_TAU_STEP * self.acc_tau_now):
            self.acc_tau_now = t
            if dt == self.acc_filter_dt:
                self.acc_filter_coef = butterworth_coeffs(t, self.acc_filter_dt)

    def inclination_error(self, q, f_b):
        """Inclination: the LMA (Section II-C, steps 1–7) on the accelerometer alone, linearised at
        ``q⁻``, and the earth-frame error ``q_m ⊗ q̄⁻`` (:func:`earth_error_quaternion`); returns its
        horizontal components ``(e_x, e_y)``."""
        p = self.p
        q_m = q
        for _ in range(p["lma_iterations"]):
            q_m = lma_step(q_m, f_b, None, self.acc_ref, self.mag_ref_fixed, lma_lambda=p["lma_lambda"],
                           lma_alpha=p["lma_alpha"], mag_weight=p["mag_weight"])
        q_e = earth_error_quaternion(q, q_m)
        return q_e[1], q_e[2]

    def check_field(self, m_e, mag_norm, dt, h_b=None):
        """Magnetic-disturbance handling: compare the norm and dip (:func:`dip_angle`) of the field
        ``m_e`` (earth axes, through the predicted attitude) with the learned ones (``mag_norm_tol``,
        ``mag_dip_tol``); learn them (τ = ``mag_ref_tau``) while the field agrees, and after a disturbance wait ``mag_recover_time``; a disturbance that agrees with
        its own running mean for ``mag_new_field_time`` becomes the new reference.

        Returns ``(head_ok, head_scale, flags, head_trusted)``: whether the heading is corrected on
        this sample, with which fraction of its gains (``mag_disturbed_gain`` when it would not be),
        and whether at full gain because the field agrees with the reference.

        During the warm-up after a start that learned the field (``mag_warm_field`` not zero) the
        unit field ``h_b`` joins the sum ``mag_warm_field`` in the gyro frame, the dip (when learned
        from data) is that of the mean field against the mean specific force, and the field is not
        tested as disturbed (the reference is still being learned).
        """
        p = self.p
        flags = 0
        warm = False
        if self.acc_warm_time < p["acc_filter_tau"] and h_b is not None and np.any(self.mag_warm_field != 0.0):
            warm = True
            self.mag_warm_field = self.mag_warm_field + _rotate(self.quat_gyr, h_b)
            f = _vec_normalize(self.acc_warm_mean)
            h = _vec_normalize(self.mag_warm_field)
            if p["mag_inclination_from_data"] and f is not None and h is not None:
                self.mag_dip_ref = math.asin(clamp(-float(f @ h), -1.0, 1.0))
        # nor over the first acc_filter_tau of its use after an explicit start: the inclination is
        # still converging, and the dip through it would look like a disturbance
        warm = warm or self.start_time < p["acc_filter_tau"]
        head_ok = False
        head_scale = 1.0
        dip = dip_angle(self.acc_ref, m_e, mag_norm)
        disturbed = False
        if self.mag_norm_ref <= 0.0:
            # First field seen (the attitude came from acc only or an explicit quaternion).
            self.mag_norm_ref = mag_norm
            if p["mag_inclination_from_data"]:
                self.mag_dip_ref = dip
        if p["mag_rejection"] and not warm:
            disturbed = (abs(mag_norm / self.mag_norm_ref - 1.0) > p["mag_norm_tol"]
                         or abs(dip - self.mag_dip_ref) > p["mag_dip_tol"])
        if not disturbed:
            self.mag_ok_time += dt
            self.mag_cand_time = 0.0
        else:
            self.mag_ok_time = 0.0
        if not disturbed and self.mag_ok_time >= p["mag_recover_time"]:
            k = lowpass_gain(dt, p["mag_ref_tau"])
            self.mag_norm_ref += k * (mag_norm - self.mag_norm_ref)
            if p["mag_inclination_from_data"]:
                self.mag_dip_ref += k * (dip - self.mag_dip_ref)
            head_ok = True
        elif not disturbed:
            flags |= FLAG_MAG_DISTURBED  # still recovering
        else:
            flags |= FLAG_MAG_DISTURBED
            if p["mag_new_field_time"] > 0.0:
                # A field that departs from the reference but agrees with itself for long enough is
                # the new local field (the sensor moved), not a passing disturbance.
                consistent = (self.mag_cand_time > 0.0
                              and abs(mag_norm / self.mag_cand_norm - 1.0) <= p["mag_norm_tol"]
                              and abs(dip - self.mag_cand_dip) <= p["mag_dip_tol"])
                if not consistent:
                    self.mag_cand_norm = mag_norm
                    self.mag_cand_dip = dip
                    self.mag_cand_time = dt
                else:
                    k = lowpass_gain(dt, p["mag_ref_tau"])
                    self.mag_cand_norm += k * (mag_norm - self.mag_cand_norm)
                    self.mag_cand_dip += k * (dip - self.mag_cand_dip)
                    self.mag_cand_time += dt
                if self.mag_cand_time >= p["mag_new_field_time"]:
                    self.mag_norm_ref = self.mag_cand_norm
                    if p["mag_inclination_from_data"]:
                        self.mag_dip_ref = self.mag_cand_dip
                    self.mag_cand_time = 0.0
                    self.mag_ok_time = 1e30
                    flags |= FLAG_MAG_NEW_FIELD
                    head_ok = True
        head_trusted = head_ok
        if not head_ok and p["mag_disturbed_gain"] > 0.0:
            head_ok = True
            head_scale = p["mag_disturbed_gain"]
        return head_ok, head_scale, flags, head_trusted

    def bias_in_motion(self, q, e, dt_acc, dt_mag, incl_ok, head_trusted):
        """Integral action on the observer error (``bias_in_motion``, outside rest): a bias ``b`` makes
        the prediction run ahead by ``b·Δt`` per sample, which the error (half-angle vector) shows
        as ``−b/2`` per second, so ``b ← b − R(q)ᵀ [2 k_b Δt_i e_x, 2 k_b Δt_i e_y, 2 k_h Δt_h e_3]``
        (``k_b`` = ``bias_gain`` when the inclination was corrected, ``k_h`` = ``bias_gain_head``
        (before the first rest at least ``warmup_bias_gain_head``) when the field agrees with the reference, else 0, and 0 for a sensor interval over 0.2 s:
        after an outage the error holds the drift of the outage, not a bias), each component bounded
        by ``bias_max``."""
        p = self.p
        gain_head = p["bias_gain_head"]
        if self.bias_rested == 0.0 and p["warmup_bias_gain_head"] > gain_head:
            gain_head = p["warmup_bias_gain_head"]  # until the first rest: the vertical bias is seen only there
        k_i = 2.0 * p["bias_gain"] * dt_acc if incl_ok and dt_acc <= 0.2 else 0.0
        k_h = 2.0 * gain_head * dt_mag if head_trusted and dt_mag <= 0.2 else 0.0
        e_b = rotate_inverse(q, np.array([k_i * e[0], k_i * e[1], k_h * e[2]]))
        b = clamp(self.gyr_bias - e_b, -p["bias_max"], p["bias_max"])
        if self.bias_wide != 0.0:  # the wide prior's filter gets the same steps
            self.bias_wide_gyr = np.where(np.isfinite(b), clamp(self.bias_wide_gyr - e_b, -p["bias_max"], p["bias_max"]),
                                          self.bias_wide_gyr)
        self.gyr_bias = np.where(np.isfinite(b), b, self.gyr_bias)  # clamp lets NaN through

    def bias_filter_restart(self):
        """``coahrs_bias_filter_restart``: the accelerometer filter starts from a steady state (a
        gap's or a levelling's sample, the end of its warm-up's running mean), and the low-passes
        that model it start from zero there too."""
        self.bias_r_lp = [0.0] * 12
        self.bias_rb_lp = [0.0] * 4

    def bias_filter_step(self, q, rate, measure, dt):
        """The bias in motion as a Kalman filter (``coahrs_bias_filter_step``, as VQF's): a bias error
        turns the attitude at ``R (b − b̂)``, which the accelerometer filter low-passes and the
        inclination correction undoes, so ``z = −rate + LP(R b̂) ≈ LP(R) b`` measures ``b`` through
        ``H``, the horizontal rows of ``LP(R)`` (the low-passes from zero: the drift acts from the
        start). Variance: from σ₀² = ``bias_sigma_init``², growing by (0.1 °/s)² per
        ``bias_forgetting_time``; measurement error ``bias_sigma_motion`` (VQF's steady-state form);
        innovations within ±``bias_max``. Until the first rest the same filter runs from the wide
        prior ``bias_max / 2``; where the two biases differ by more than σ₀ the prior was wrong, and
        the filter takes the wide one's bias and covariance."""
        p = self.p
        if not (dt > 0.0 and dt <= _REAL_MAX):
            return
        c = self.acc_filter_coef
        r = [1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]), 2.0 * (q[1] * q[2] - q[0] * q[3]), 2.0 * (q[1] * q[3] + q[0] * q[2]),
             2.0 * (q[1] * q[2] + q[0] * q[3]), 1.0 - 2.0 * (q[1] * q[1] + q[3] * q[3]), 2.0 * (q[2] * q[3] - q[0] * q[1])]
        b = self.gyr_bias
        rb = [r[0] * b[0] + r[1] * b[1] + r[2] * b[2], r[3] * b[0] + r[4] * b[1] + r[5] * b[2]]

        def step(s, k, x):
            y = c[0] * x + s[k]
            s[k] = c[1] * x - c[3] * y + s[k + 1]
            s[k + 1] = c[2] * x - c[4] * y
            return y

        h = [step(self.bias_r_lp, 2 * i, r[i]) for i in range(6)]
        z = [-rate[0] + step(self.bias_rb_lp, 0, rb[0]), -rate[1] + step(self.bias_rb_lp, 2, rb[1])]
        v = _BIAS_DRIFT * _BIAS_DRIFT * dt / p["bias_forgetting_time"]
        _variance_grow(self.bias_p, v, p["bias_sigma_init"])
        if self.bias_wide != 0.0:
            _variance_grow(self.bias_wide_p, v, _wide_sigma(p))
        if not measure or not p["bias_sigma_motion"] > 0.0:
            return
        w = _steady_variance(p["bias_sigma_motion"], v)
        self.gyr_bias, self.bias_p = _filter_update(self.gyr_bias, self.bias_p, h, z, w, p["bias_max"])
        if self.bias_wide != 0.0:
            self.bias_wide_gyr, self.bias_wide_p = _filter_update(self.bias_wide_gyr, self.bias_wide_p, h, z, w,
                                                                  p["bias_max"])
            d = [self.bias_wide_gyr[i] - self.gyr_bias[i] for i in range(3)]
            s0 = p["bias_sigma_init"]
            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > s0 * s0:
                self.gyr_bias = np.array(self.bias_wide_gyr, dtype=float)
                self.bias_p = list(self.bias_wide_p)
                self.bias_wide = 0.0

    def track_hard_iron(self, mag, dt):
        """Online hard-iron tracking (``coahrs_hard_iron_update``; docs/algorithm.md, "Online hard-iron
        tracking"): samples on the sphere ``‖m − b‖ = r`` satisfy ``‖m‖² = 2 m·b + c``; exponentially
        weighted least squares (weight ``Δt``, forgetting ``mag_hard_iron_tau``) in the centred form
        ``2 Cov(m) b = Cov(m, ‖m‖²)``, m in units of the first field's norm.  ``mag_hard_iron`` is
        replaced only when, with ``F² = mean ‖m‖²``, the residual RMS is at most
        ``mag_hard_iron_max_residual·F²`` (the samples lie on a sphere; otherwise the fit starts again), the smallest Cholesky pivot of ``Cov(m)`` is at least ``(mag_hard_iron_min_spread·F)²``
        (every direction explored), the likely error ``RMS/(2 sqrt(min pivot))`` is at most
        ``mag_hard_iron_max_error·F``; once one is adopted (``mag_hi_radius`` > 0, cleared by a
        restart), only on samples within three times the residual bound of its sphere."""
        p = self.p
        if self.mag_hi_scale <= 0.0:
            self.mag_hi_scale = _norm(mag)
        m = mag / self.mag_hi_scale
        y = float(m @ m)
        w = dt
        x = np.array([1.0, m[0], m[1], m[2], m[0] * m[0], m[0] * m[1], m[0] * m[2], m[1] * m[1], m[1] * m[2],
                      m[2] * m[2], y * m[0], y * m[1], y * m[2], y, y * y])
        with np.errstate(over="ignore", invalid="ignore"):
            self.mag_hi_sums = self.mag_hi_sums * math.exp(-dt / p["mag_hard_iron_tau"]) + w * x
        if not np.all(np.isfinite(self.mag_hi_sums)):
            # A reading or step so large that a sum overflowed: start the fit again.
            self.mag_hi_sums = np.zeros(15)
            self.mag_hi_radius = 0.0
            return
        S = self.mag_hi_sums * (1.0 / self.mag_hi_sums[0])
        mean = S[1:4]
        y_mean = S[13]
        cmy = S[10:13] - y_mean * mean
        cov = np.array([[S[4], S[5], S[6]], [S[5], S[7], S[8]], [S[6], S[8], S[9]]]) - np.outer(mean, mean)
        # Cholesky by hand, pivot by pivot, to stop where C stops (a pivot at or below eps).
        pivots = []
        L = np.zeros((3, 3))
        for j in range(3):
            d = cov[j, j] - float(L[j, :j] @ L[j, :j])
            if not d > EPS:
                return
            pivots.append(d)
            L[j, j] = math.sqrt(d)
            for i in range(j + 1, 3):
                L[i, j] = (cov[i, j] - float(L[i, :j] @ L[j, :j])) / L[j, j]
        z = np.zeros(3)
        for i in range(3):
            z[i] = (cmy[i] - float(L[i, :i] @ z[:i])) / L[i, i]
        b = np.zeros(3)
        for i in (2, 1, 0):
            b[i] = (z[i] - float(L[i + 1:, i] @ b[i + 1:])) / L[i, i]
        b = 0.5 * b
        r2 = y_mean - 2.0 * float(mean @ b) + float(b @ b)
        res = S[14] - y_mean * y_mean - 2.0 * float(b @ cmy)
        if not r2 > 0.0:
            return
        max_res = p["mag_hard_iron_max_residual"] * y_mean  # scales from mean ‖m‖², not the fitted r²
        if not res <= max_res * max_res:
            # Not one sphere (the offset changed): start the fit again from the next sample.
            self.mag_hi_sums = np.zeros(15)
            self.mag_hi_radius = 0.0
            return
        if (min(pivots) < p["mag_hard_iron_min_spread"] ** 2 * y_mean
                or res > 4.0 * p["mag_hard_iron_max_error"] ** 2 * y_mean * min(pivots)):
            return
        if self.mag_hi_radius > 0.0:
            # An offset adopted since the last restart: this sample must lie on its sphere (at the
            # start of a change the window still passes as one sphere, pulled towards the newest
            # samples, which do not).
            r_a = self.mag_hi_radius / self.mag_hi_scale
            u = m - self.mag_hard_iron / self.mag_hi_scale
            if abs(float(u @ u) - r_a * r_a) > 3.0 * max_res:
                return
        if self.mag_hi_radius <= 0.0:
            # A new sphere, not a drift of the old one: learn the field's norm and dip again.
            self.mag_norm_ref = 0.0
            self.mag_warm_field = np.zeros(3)
        self.mag_hard_iron = b * self.mag_hi_scale
        self.mag_hi_radius = math.sqrt(r2) * self.mag_hi_scale

    def update(self, gyr, acc, mag, dt):
        """One sample of ``coahrs_observer_update`` (the gap test, then ``coahrs_update_extended``); returns its
        ``FLAG_*`` bits (also in ``last_flags``)."""
        gap = gap_restart(self, float(dt))
        self.last_flags = self._update(gyr, acc, mag, dt) | gap
        return self.last_flags

    def _update(self, gyr, acc, mag, dt):
        """``coahrs_update_extended``."""
        p = self.p
        flags = FLAG_GYR_SATURATED if gyr_saturated(gyr, p["gyr_range"]) else 0
        dt = float(dt)
        omega = np.zeros(3)
        e = np.zeros(3)
        head_ok = False
        head_scale = 1.0
        head_trusted = False
        at_rest = False

        # Step 1, mounting; which measurements are usable.
        gyr = _mount(p["mount_gyr"], self.mount_identity["mount_gyr"], gyr)
        acc = _mount(p["mount_acc"], self.mount_identity["mount_acc"], acc)
        have_gyr = bool(np.all(np.isfinite(gyr)))
        f_b = _vec_normalize(acc)
        have_acc = f_b is not None
        acc_norm = _norm(acc) if have_acc else 0.0
        have_mag = False
        h_b = None
        mag_norm = 0.0
        if mag is not None:
            mag = _mount(p["mount_mag"], self.mount_identity["mount_mag"], mag)
            if p["mag_hard_iron_tracking"] and np.all(np.isfinite(mag)):
                if math.isfinite(dt) and dt > 0.0 and _norm(mag) > 0.0:
                    self.track_hard_iron(mag, dt)
                mag = mag - self.mag_hard_iron
            h_b = _vec_normalize(mag)
            have_mag = h_b is not None
            if have_mag and have_acc and _norm(_cross(f_b, h_b)) < PARALLEL_TOL:
                have_mag = False
            mag_norm = _norm(mag) if have_mag else 0.0
        if not have_mag:
            flags |= FLAG_NO_MAG
        if not have_acc:
            flags |= FLAG_NO_ACC

        # Step 2, initialisation from the first usable sample.
        if not self.initialised:
            if not have_acc:
                flags |= FLAG_UNINITIALISED
            else:
                self.init_extended(acc, acc_norm, f_b, mag if have_mag else None, mag_norm,
                                   h_b if have_mag else None, dt)
                flags |= FLAG_INITIALISED
            self.last_flags = flags
            return flags
        if not (math.isfinite(dt) and dt > 0.0):
            flags |= FLAG_BAD_DT
            self.last_flags = flags
            return flags
        if self.acc_warm_time < 1e30:
            self.acc_warm_time += dt  # the warm-up's clock
        if self.acc_norm_ref <= 0.0 and have_acc:
            # initialised from an explicit quaternion: the rest detector's filters start at this
            # sample, as at a start from data
            self.rest_acc_lp = acc.copy()
            self.rest_gyr_lp = gyr.copy() if have_gyr else np.zeros(3)
            self.acc_norm_ref = acc_norm
        # Slower sensors (NaN rows between their samples) and missing samples: each sensor's
        # corrections, filters and timers step over the time since its previous sample.
        dt_acc, self.acc_elapsed, self.acc_interval = sensor_step(self.acc_elapsed, self.acc_interval, have_acc, dt)
        dt_mag, self.mag_elapsed, self.mag_interval = sensor_step(self.mag_elapsed, self.mag_interval, have_mag, dt)

        # Step 3, prediction (eq. 1) with the bias-corrected rate, for the estimate and the frame.
        q = self.quat.copy()
        omega = np.zeros(3)
        if have_gyr:
            q, omega, have_gyr = self.predict(q, gyr, dt)
        if have_gyr:
            self.last_tilt_rate = _tilt_rate(q, omega)
        if not have_gyr or flags & FLAG_GYR_SATURATED:
            # the rotation this sample missed (or clipped), and the levelling's window after it
            self.outage_tilt += self.last_tilt_rate * dt
            self.relevel_window_clear()
        elif self.outage_tilt > RELEVEL_MIN_ANGLE:
            q, levelled = self.relevel(q, acc, f_b, have_acc, dt_acc, dt)
            if levelled:
                flags |= FLAG_INITIALISED  # the inclination set from the accelerometer
        if not have_gyr:
            flags |= FLAG_BAD_GYR
        q_pred = q.copy()

        # Rest detection, and what is learned at rest.
        if have_gyr:
            at_rest = self.detect_rest(gyr, acc if have_acc else None, dt, dt_acc)
        else:
            self.restart_rest()
            at_rest = False
        if at_rest:
            flags |= FLAG_REST
            self.bias_rested = 1.0  # the bias is learned: the warm-up gains end
            self.learn_at_rest(acc_norm if have_acc else None, dt, dt_acc, bool(flags & FLAG_GYR_SATURATED))
        else:
            if self.bias_rest_age == 0.0:
                self.bias_rest_end()  # the rest ended: take back its last samples
            if self.bias_rest_age < 1e30 and dt <= _REAL_MAX:
                self.bias_rest_age += dt

        # Inclination: the LMA on the accelerometer alone (rejected, filtered).
        incl_ok = have_acc
        if have_acc and p["acc_rejection"] and self.acc_disturbed(acc_norm, omega, have_gyr):
            incl_ok = False
            flags |= FLAG_ACC_DISTURBED
        f_raw = f_b  # the measured unit specific force (the filter's output replaces f_b)
        if have_acc and p["acc_filter_tau"] > 0.0:
            f_b = self.filter_acc(acc, dt_acc)
            if f_b is None:
                incl_ok = False
        if incl_ok:
            e[0], e[1] = self.inclination_error(q, f_b)

        # Heading: the magnetometer, checked against the learned field.
        if have_mag and self.mag_norm_ref <= 0.0 and have_acc:
            # The first field after a start without one (an explicit attitude, or gravity alone):
            # its dip from the two measured vectors, as a start from data takes it, not through an
            # attitude that may still be far off
            if p["mag_inclination_from_data"]:
                self.mag_dip_ref = math.asin(clamp(-float(f_raw @ h_b), -1.0, 1.0))
            self.mag_norm_ref = mag_norm
        if have_mag:
            m_e = _rotate(q, mag)  # for the disturbance test and the heading alike
            head_ok, head_scale, mag_flags, head_trusted = self.check_field(m_e, mag_norm, dt_mag, h_b)
            flags |= mag_flags
            if head_ok and self.explicit_start_warming() and e[0] * e[0] + e[1] * e[1] > 0.007596123493895969:
                # An explicit start whose inclination is still more than 10° off: the heading
                # measured through it is wrong too; those so far are forgotten, and the first field
                # used once the inclination is right replaces the heading.
                head_ok = head_trusted = False
                self.start_time = 0.0
            if head_ok:
                e[2] = heading_error(p["frame"], m_e)
                if self.start_time < 1e30:
                    self.start_time += dt_mag  # the fields used since the start

        # Steps 6–7 on the earth-frame error (eqs. 9–11, 13), applied from the left.
        if incl_ok or head_ok:
            if math.sqrt(e[0] * e[0] + e[1] * e[1]) > p["boundary_layer"] or abs(e[2]) > p["boundary_layer"]:
                flags |= FLAG_SATURATED
            d1, d2 = earth_correction_quaternions(e, p["k_sat"], p["k_lin"], p["boundary_layer"],
                                                  np.array([dt_acc, dt_acc, dt_mag]), head_scale)
            q = _qmul(d1, q)
            q = _qmul(d2, q)                                 # q ← δ_K2 ⊗ δ_K1 ⊗ q⁻
            # After an initialisation (from data, or an explicit attitude: a start) the heading gain
            # is at least 1/t (t since then, the first sample's step included): the running mean of
            # the headings since the start, until the tuned gain takes over.  The part above k_lin's is a rotation of its own about the
            # vertical, so that it cannot tilt the estimate.
            # Until the first rest it is at least warmup_k_lin_head (an unlearned gyro bias drifts the
            # heading faster than k_lin_head brings it back).
            k_head = dt_mag / self.start_time if self.start_time > 0.0 else 0.0  # no field used yet
            if self.bias_rested == 0.0 and p["warmup_k_lin_head"] * dt_mag > k_head:
                k_head = p["warmup_k_lin_head"] * dt_mag
            k_lin_dt = min(p["k_lin"][2] * dt_mag, 1.0)
            if k_head > k_lin_dt:
                k_extra = min(k_head, 1.0) - k_lin_dt
                q = _qmul(quat_normalize(np.array([1.0, 0.0, 0.0, k_extra * e[2] * head_scale])), _quat_normalize_or_keep(q)[0])
            self.last_error = rotate_inverse(q, e)
            # Not while the heading waits for a known field after a saturation either: the error
            # then holds what the clipped rate missed, not a bias.
            after_saturation = self.heading_pending and self.mag_norm_ref > 0.0
            # Not the inclination part on a sample whose specific force departs from g by more than
            # bias_acc_tol (a linear or lever-arm acceleration would be learned as a bias).
            incl_bias = incl_ok and not abs(acc_norm / self.acc_norm_ref - 1.0) > p["bias_acc_tol"]
            # Nor while the body turns faster than bias_gyr_max: a lever arm's accelerations grow
            # with ω², and where their sum with gravity has g's norm the test above passes them.
            incl_bias = incl_bias and not (have_gyr and _norm(omega) > p["bias_gyr_max"])
            # Nor from an inclination error over 5° (a half-angle component of sin 2.5°): a wrong
            # attitude, not a bias, which would wind the integral up towards bias_max.
            incl_bias = incl_bias and not (e[0] * e[0] + e[1] * e[1] > 0.001902650954127234)
            # Nor the heading part from a heading error over 20°, for the same reason (a start far
            # off learned 0.8 °/s from it); not 5°: the warm-up's heading gain leaves a vertical
            # bias b at b / 0.3 s, up to 16.7° at bias_max.
            head_bias = head_trusted and not (e[2] * e[2] > 0.030153689607045803)
            # And not over the warm-up of an explicit start (its accelerometer has none): the
            # errors of its convergence are its own, not a bias.
            explicit_warming = self.explicit_start_warming()
            if p["bias_sigma_motion"] > 0.0 and p["acc_filter_tau"] > 0.0:
                incl_bias = False  # the inclination part is the Kalman filter's (bias_filter_step)
            if (p["bias_in_motion"] and not at_rest and have_gyr and (incl_bias or head_bias)
                    and not flags & FLAG_GYR_SATURATED and not after_saturation and not explicit_warming):
                self.bias_in_motion(q, e, dt_acc, dt_mag, incl_bias, head_bias)
        if p["bias_sigma_motion"] > 0.0 and have_acc and p["acc_filter_tau"] > 0.0 and self.acc_filter_dt > 0.0:
            # Step 8 with the Kalman filter: on every accelerometer sample; it measures where the
            # inclination's part would learn (the same tests but the norm's), outside the filter's
            # warm-up and the warm-up of an explicit start.
            after_sat = self.heading_pending and self.mag_norm_ref > 0.0
            measure = (incl_ok and p["bias_in_motion"] and not at_rest and have_gyr
                       and not flags & FLAG_GYR_SATURATED and not after_sat
                       and not self.acc_warm_time < p["acc_filter_tau"]
                       and not self.explicit_start_warming())
            # nor while a levelling is due: the filter's frame missed the outage's rotation
            measure = measure and not self.outage_tilt > RELEVEL_MIN_ANGLE
            measure = measure and not (_norm(omega) > p["bias_gyr_max"])
            measure = measure and not (e[0] * e[0] + e[1] * e[1] > 0.001902650954127234)
            if head_trusted and self.acc_warm_time < p["acc_filter_tau"]:
                # the warm-up's running mean is not the modelled low-pass; without a field they run on
                self.bias_filter_restart()
            d = _qmul(q, np.array([q_pred[0], -q_pred[1], -q_pred[2], -q_pred[3]]))
            d1, d2 = (-d[1], -d[2]) if d[0] < 0.0 else (d[1], d[2])
            self.bias_filter_step(q, (2.0 * d1 / dt_acc, 2.0 * d2 / dt_acc), measure, dt_acc)
        if self.bias_converged():
            flags |= FLAG_BIAS_CONVERGED
        if flags & FLAG_GYR_SATURATED:
            # A clipped rate turned the prediction by less than the body turned: the heading,
            # which only the slow magnetometer correction brings back, is not known any more.
            self.heading_pending = True
        elif self.heading_pending and head_trusted:
            q, ok = _quat_normalize_or_keep(q)
            if ok:
                # The first trusted field after a start from gravity alone or a saturation.
                q = set_heading(p["frame"], q, mag)
                self.heading_pending = False
                flags |= FLAG_HEADING_SET
        q, ok = _quat_normalize_or_keep(q)
        if ok:
            self.quat = q
        self.last_flags = flags
        return flags


def estimate_extended(gyr, acc, mag, *, dt, params: dict | None = None, quat0=None, observer=None):
    """Run :class:`ExtendedReferenceObserver` over a recording; ``dt`` is a scalar or an ``(N,)`` array.

    ``params`` is a C parameter dict (``coahrs._core.default_params("extended")`` by default);
    ``observer`` continues an existing twin instead (``params`` and ``quat0`` are then ignored).
    Returns ``(quat (N, 4), flags (N,) uint32, gyr_bias (N, 3))``, each row after its sample, as the C
    ``Observer.update_batch`` does.
    """
    obs = observer if observer is not None else ExtendedReferenceObserver(params, quat0)
    n = len(gyr)
    dts = np.broadcast_to(np.asarray(dt, dtype=float), (n,))
    out = np.empty((n, 4))
    flags = np.empty(n, dtype=np.uint32)
    bias = np.empty((n, 3))
    for i in range(n):
        flags[i] = obs.update(gyr[i], acc[i], None if mag is None else mag[i], dts[i])
        out[i] = obs.quat
        bias[i] = obs.gyr_bias
    return out, flags, bias
