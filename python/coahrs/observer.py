"""User-facing API over the C core: :func:`estimate` (batch) and :class:`Observer` (streaming).

Both run the same C function per sample (``coahrs_observer_update``), so feeding a recording
sample by sample through :class:`Observer` gives the same result as :func:`estimate` to the last
bit, and a saved :attr:`Observer.state` resumes exactly.
"""

from __future__ import annotations

import math
import numbers
import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from . import _core
from .arguments import describe, positive
from .gyro_bias import still_gyr_bias

__all__ = ["estimate", "estimate_many", "Observer", "Estimate", "default_params", "time_steps", "VARIANTS", "FRAMES",
           "DTYPES", "PARAM_DOC"]

#: ``paper``: the observer of Fourati et al. 2014 as published. ``extended``: the same structure
#: with gyro-bias estimation, accelerometer filtering and magnetic-disturbance rejection (causal,
#: streaming). ``offline``: the extended observer run forward, backward and forward again over a
#: whole recording, the two directions averaged (uses future samples; batch only).
VARIANTS = ("paper", "extended", "offline")
FRAMES = ("NED", "ENU")
#: ``dtype`` of :func:`estimate` and :class:`Observer`: the precision of the C core that runs
#: (``float64``: coahrs._core; ``float32``: coahrs._core_f, the core built with COAHRS_USE_FLOAT,
#: as on a microcontroller) and the dtype of the batch outputs (``quat``, ``gyr_bias``).
DTYPES = ("float64", "float32")


def _precision(dtype):
    """``(numpy dtype, the core's Observer class)`` for a ``dtype`` argument (ValueError naming it
    otherwise)."""
    try:
        dt = np.dtype(dtype)
    except TypeError:
        dt = None
    if dt is None or dt.name not in DTYPES or dtype is None:
        raise ValueError(f"dtype must be numpy.float64 or numpy.float32 (or their names), got {dtype!r}")
    if dt.name == "float64":
        return dt, _core.Observer
    try:
        # The single-precision build is a module of its own (built from the same _core.cpp).
        from ._core_f import Observer as single_precision_observer
    except ImportError as exc:  # a build from an older CMakeLists.txt
        raise RuntimeError("dtype=float32 needs coahrs._core_f, the single-precision build of the core, "
                           "which this installation lacks (reinstall coahrs)") from exc
    return dt, single_precision_observer

#: User-facing parameter names (units in the name where they have one) -> what they mean, with
#: the variants that take them in brackets where not every variant does (the CLI's help lists them).
PARAM_DOC = {
    "k_sat": "switching gains k1..k3 of eq. 11 (1/s), scalar or 3 values",
    "k_lin": "linear gains k4..k6 of eq. 11 (1/s), scalar or 3 values",
    "boundary_layer": "boundary layer rho of eq. 13 (dimensionless)",
    "lma_lambda": "LMA damping lambda (dimensionless)",
    "lma_alpha": "LMA step fraction alpha (dimensionless)",
    "lma_iterations": "LMA iterations per sample",
    "mag_weight": "magnetometer residual weight relative to the accelerometer",
    "mag_inclination_deg": "magnetic inclination theta of eq. 16 (deg); None = learn from the first sample",
    "mount_gyr": "rotation from gyroscope axes to body axes (3x3, quaternion or scipy Rotation)",
    "mount_acc": "rotation from accelerometer axes to body axes",
    "mount_mag": "rotation from magnetometer axes to body axes",
    "init_time_s": "initialisation phase (s): for this long after each start the linear gains are at least "
                   "20/s, falling to nothing at its end, so a start of any error is forgotten within it; 0 = the "
                   "published gains from the start",
}

# Parameters of the extended (and offline) variant: user name -> (C field, factor to the C unit, kind, doc).
_DEG = math.pi / 180.0
_EXTENDED = {
    "k_sat_incl": ("k_sat", (0, 1), "gain", "switching gain on the inclination error (1/s)"),
    "k_sat_head": ("k_sat", (2,), "gain", "switching gain on the heading error (1/s)"),
    "k_lin_incl": ("k_lin", (0, 1), "gain", "linear gain on the inclination error (1/s)"),
    "k_lin_head": ("k_lin", (2,), "gain", "linear gain on the heading error (1/s)"),
    "acc_filter_tau_s": ("acc_filter_tau", 1.0, "real",
                         "time constant of the accelerometer low-pass in the gyro-integrated frame (s); 0 = raw"),
    "acc_filter_tau_clean_s": ("acc_filter_tau_clean", 1.0, "real",
                               "the same while the specific force stays within acc_clean_tol of the filtered gravity "
                               "(rotation without acceleration), acc_filter_tau_s from there on (s); 0 = a fixed "
                               "time constant"),
    "acc_clean_tol": ("acc_clean_tol", 1.0, "real",
                      "RMS departure of the specific force from the filtered gravity, over about 1 s, at which the "
                      "accelerometer filter's time constant is acc_filter_tau_s again (fraction of g)"),
    "acc_rejection": ("acc_rejection", 1, "switch", "skip the inclination correction on out-of-bounds samples"),
    "acc_rejection_norm": ("acc_rejection_norm", 1.0, "real", "tolerated | |a|/g - 1 | (dimensionless)"),
    "acc_rejection_gyr_dps": ("acc_rejection_gyr", _DEG, "real", "tolerated rotation rate (deg/s)"),
    "bias_at_rest": ("bias_at_rest", 1, "switch", "learn the gyro bias while at rest"),
    "rest_gyr_th_dps": ("rest_gyr_th", _DEG, "real",
                        "rest: low-passed rate and the RMS of the rate about it below this (deg/s)"),
    "rest_acc_th": ("rest_acc_th", 1.0, "real", "rest: RMS of a about low-passed a below this fraction of g"),
    "rest_min_time_s": ("rest_min_time", 1.0, "real", "rest: conditions held this long (s)"),
    "rest_filter_tau_s": ("rest_filter_tau", 1.0, "real", "time constant of the rest detector's filters (s)"),
    "bias_rest_tau_s": ("bias_rest_tau", 1.0, "real", "time constant of the bias average at rest (s)"),
    "bias_in_motion": ("bias_in_motion", 1, "switch", "integral action on the observer error in motion"),
    "bias_gain": ("bias_gain", 1.0, "real", "integral gain of the bias in motion, on the inclination error (1/s^2), "
                  "where bias_sigma_motion_dps is 0"),
    "bias_sigma_motion_dps": ("bias_sigma_motion", _DEG, "real",
                              "error of the bias measured from the inclination corrections in motion (deg/s): the "
                              "bias in motion as a Kalman filter; 0 = the integral of bias_gain instead"),
    "bias_forgetting_time_s": ("bias_forgetting_time", 1.0, "real",
                               "time (s) in which the bias's variance grows by (0.1 deg/s)^2: how fast it may drift"),
    "bias_sigma_init_dps": ("bias_sigma_init", _DEG, "real",
                            "the gyro bias's standard deviation at the start (deg/s), the Kalman filter's prior: "
                            "0.5 for a calibrated sensor; until the first rest a second filter from "
                            "bias_max_dps / 2 takes over where the data put the bias further than this from "
                            "the first's, so a consumer MEMS gyro needs no setting (half its datasheet's "
                            "zero-rate offset, 2.5 for +-5 deg/s, starts there at once)"),
    "bias_gain_head": ("bias_gain_head", 1.0, "real",
                       "the same on the heading error, while the field agrees with the reference (1/s^2)"),
    "bias_acc_tol": ("bias_acc_tol", 1.0, "real",
                     "the inclination part of the bias in motion only while | |a|/g - 1 | <= this (fraction of g; "
                     "0.03: larger linear or lever-arm accelerations tilt the measured vertical and the integral "
                     "would learn them as a bias; >= 100: on every sample)"),
    "bias_gyr_max_dps": ("bias_gyr_max", _DEG, "real",
                         "the inclination part of the bias in motion only while |w| <= this (deg/s; 344 = 6 rad/s: "
                         "a lever arm's accelerations grow with w^2 and pass the bias_acc_tol test where their sum "
                         "with gravity happens to have g's norm)"),
    "bias_max_dps": ("bias_max", _DEG, "real", "bound on each gyro-bias component (deg/s)"),
    "warmup_k_lin_head": ("warmup_k_lin_head", 1.0, "real",
                          "until the first rest (gyro bias not yet learned), k_lin_head is at least this (1/s; "
                          "0.3: the bias is learned from the heading while an unlearned one would drift it; 0: off)"),
    "warmup_bias_gain_head": ("warmup_bias_gain_head", 1.0, "real",
                              "until the first rest, bias_gain_head is at least this (1/s^2; 0.01, 0: off)"),
    "mag_rejection": ("mag_rejection", 1, "switch", "no heading correction while the field is disturbed"),
    "mag_norm_tol": ("mag_norm_tol", 1.0, "real", "tolerated | |m|/|m_ref| - 1 | (dimensionless)"),
    "mag_dip_tol_deg": ("mag_dip_tol", _DEG, "real", "tolerated departure of the dip angle (deg)"),
    "mag_ref_tau_s": ("mag_ref_tau", 1.0, "real", "time constant for learning the field's norm and dip (s)"),
    "mag_disturbed_gain": ("mag_disturbed_gain", 1.0, "real",
                           "fraction of the heading gains kept while the field is disturbed (0 = stop)"),
    "mag_recover_time_s": ("mag_recover_time", 1.0, "real",
                           "after a disturbance, the field must agree this long (s) before heading corrections resume"),
    "mag_new_field_time_s": ("mag_new_field_time", 1.0, "real",
                             "a self-consistent disturbance lasting this long (s) becomes the reference; 0 = never"),
    "mag_hard_iron_tracking": ("mag_hard_iron_tracking", 1, "switch",
                               "track a hard-iron offset online (sphere fit of the field) and subtract it"),
    "mag_hard_iron_tau_s": ("mag_hard_iron_tau", 1.0, "real", "forgetting time constant of the hard-iron fit (s)"),
    "mag_hard_iron_min_spread": ("mag_hard_iron_min_spread", 1.0, "real",
                                 "hard-iron fit adopted only when the field's standard deviation in the "
                                 "least-explored direction is at least this fraction of its norm"),
    "mag_hard_iron_max_error": ("mag_hard_iron_max_error", 1.0, "real",
                                "hard-iron fit adopted only when its likely error along the least-explored "
                                "direction is below this fraction of the field norm"),
    "mag_hard_iron_max_residual": ("mag_hard_iron_max_residual", 1.0, "real",
                                   "... and the RMS of (|m - b|^2 - r^2)/r^2 is below this"),
}
#: Parameters of every variant that live in the same kind of table (bad-data handling).
_COMMON = {
    "gyr_range_dps": ("gyr_range", _DEG, "real",
                      "gyroscope measuring range (deg/s): readings at or beyond it are flagged GYR_SATURATED; 0 = unknown"),
    "max_dt_s": ("max_dt", 1.0, "real",
                 "longest time step integrated (s): a larger one is a gap, flagged GAP, and the attitude is "
                 "initialised again from acc/mag; 0 = no limit"),
}
for _name, (_c, _f, _k, _doc) in _EXTENDED.items():
    PARAM_DOC[_name] = _doc + " [extended, offline]"
for _name, (_c, _f, _k, _doc) in _COMMON.items():
    PARAM_DOC[_name] = _doc
PARAM_DOC["k_sat"] += " [paper]"
PARAM_DOC["k_lin"] += " [paper]"
PARAM_DOC["mag_weight"] += " [paper]"
PARAM_DOC["init_time_s"] += " [paper; the extended variant's start is always its warm-up]"
#: Paper-only parameters: the extended variant takes its gains per error component instead
#: (k_*_incl, k_*_head) and has no joint acc/mag LMA, so no magnetometer weight.
_PAPER_ONLY = ("k_sat", "k_lin", "mag_weight", "init_time_s")


def _core_variant(variant: str) -> str:
    return "paper" if variant == "paper" else "extended"


def default_params(variant: str = "extended") -> dict:
    """The default parameters of ``variant``, with their user-facing names (see ``docs/algorithm.md``).

    The paper variant has no extended parameters; ``extended`` and ``offline`` share theirs.
    """
    _check_variant(variant)
    c = _core.default_params(_core_variant(variant))
    d = {
        "k_sat": tuple(float(v) for v in c["k_sat"]),
        "k_lin": tuple(float(v) for v in c["k_lin"]),
        "boundary_layer": float(c["boundary_layer"]),
        "lma_lambda": float(c["lma_lambda"]),
        "lma_alpha": float(c["lma_alpha"]),
        "lma_iterations": int(c["lma_iterations"]),
        "mag_weight": float(c["mag_weight"]),
        "init_time_s": float(c["init_time"]),
        "mag_inclination_deg": None if c["mag_inclination_from_data"] else math.degrees(c["mag_inclination"]),
        "mount_gyr": None,
        "mount_acc": None,
        "mount_mag": None,
    }
    for name, (field, factor, _kind, _doc) in _COMMON.items():
        d[name] = float(c[field]) / factor
    if variant != "paper":
        for key in _PAPER_ONLY:
            del d[key]
        for name, (field, factor, kind, _doc) in _EXTENDED.items():
            if kind == "gain":
                d[name] = float(c[field][factor[0]])
            else:
                d[name] = bool(c[field]) if kind == "switch" else float(c[field]) / factor
    return d


def _as_mount(name: str, value) -> list:
    """A mounting rotation as 9 row-major floats, from a matrix, a quaternion or a scipy Rotation."""
    if value is None:
        return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    if hasattr(value, "as_matrix"):
        m = np.asarray(value.as_matrix(), dtype=float)
    else:
        try:
            m = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a 3x3 rotation matrix, a [w, x, y, z] quaternion or a "
                             f"scipy Rotation, got {value!r}") from None
        if m.shape == (4,):
            from .quaternion import quat_to_matrix

            n = np.linalg.norm(m)
            if not (np.isfinite(n) and n > 0):
                raise ValueError(f"{name} quaternion must be non-zero and finite, got {value!r}")
            m = quat_to_matrix(m / n)
    if m.shape != (3, 3):
        raise ValueError(f"{name} must be a 3x3 rotation matrix, a [w, x, y, z] quaternion or a "
                         f"scipy Rotation, got an array of shape {m.shape}")
    return [float(v) for v in m.ravel()]


def _gains(name: str, value) -> list:
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a scalar or 3 values (1/s), got {value!r}") from None
    if arr.size == 1:
        arr = np.repeat(arr, 3)
    if arr.size != 3:
        raise ValueError(f"{name} must be a scalar or 3 values (1/s), got {value!r}")
    return [float(v) for v in arr]


def _core_params(frame: str, params: dict, variant: str = "extended") -> dict:
    """Translate user-facing parameters into the C ``CoahrsParams`` fields, validating them."""
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
    unknown = sorted(set(params) - set(PARAM_DOC))
    if unknown:
        known = ", ".join(sorted(PARAM_DOC))
        raise ValueError(f"unknown parameter {unknown[0]!r}; the parameters are: {known}")
    if variant == "paper":
        extended = sorted(set(params) & set(_EXTENDED))
        if extended:
            raise ValueError(f"parameter {extended[0]!r} belongs to the extended and offline variants, "
                             f"not to variant='paper'")
    else:
        paper = sorted(set(params) & set(_PAPER_ONLY))
        if paper == ["init_time_s"]:
            raise ValueError(f"parameter 'init_time_s' belongs to variant='paper'; the {variant} variant needs "
                             f"none: after any start its heading is the running mean of the fields since then")
        if paper:
            paper = [k for k in paper if k != "init_time_s"]
            raise ValueError(f"parameter {paper[0]!r} belongs to variant='paper'; the {variant} variant takes "
                             f"k_sat_incl, k_sat_head, k_lin_incl, k_lin_head (1/s) and has no mag_weight")
    c = _core.default_params(_core_variant(variant))
    c["frame"] = _core.FRAME_NED if frame == "NED" else _core.FRAME_ENU
    for key, value in params.items():
        if key in _EXTENDED or key in _COMMON:
            field, factor, kind, _doc = _EXTENDED[key] if key in _EXTENDED else _COMMON[key]
            if kind == "gain":
                try:
                    v = float(value)
                except (TypeError, ValueError):
                    raise ValueError(f"{key} must be a number (1/s), got {value!r}") from None
                c[field] = [float(x) for x in c[field]]
                for i in factor:
                    c[field][i] = v
                continue
            if kind == "switch":
                if not isinstance(value, (bool, np.bool_)) and value not in (0, 1):
                    raise ValueError(f"{key} must be True or False, got {value!r}")
                c[field] = bool(value)
            else:
                try:
                    v = float(value)
                except (TypeError, ValueError):
                    raise ValueError(f"{key} must be a number, got {value!r}") from None
                c[field] = v * factor
            continue
        if key in ("k_sat", "k_lin"):
            c[key] = _gains(key, value)
        elif key == "init_time_s":
            try:
                c["init_time"] = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"init_time_s must be a number of seconds, got {value!r}") from None
        elif key in ("mount_gyr", "mount_acc", "mount_mag"):
            c[key] = _as_mount(key, value)
        elif key == "mag_inclination_deg":
            if value is None:
                c["mag_inclination_from_data"] = True
            else:
                try:
                    v = float(value)
                except (TypeError, ValueError):
                    raise ValueError(f"mag_inclination_deg must be a number in [-90, 90] or None, got {value!r}") from None
                if not (-90.0 <= v <= 90.0):
                    raise ValueError(f"mag_inclination_deg must be in [-90, 90] or None, got {value!r}")
                c["mag_inclination"] = math.radians(v)
                c["mag_inclination_from_data"] = False
        elif key == "lma_iterations":
            if not isinstance(value, numbers.Integral) or isinstance(value, bool):
                raise ValueError(f"lma_iterations must be an integer in [1, 100], got {value!r}")
            c[key] = int(value)
        else:
            try:
                c[key] = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{key} must be a number, got {value!r}") from None
    try:
        _core.check_params(c)
    except ValueError as exc:
        raise ValueError(_user_message(str(exc))) from None
    return c


def core_params(frame: str = "NED", variant: str = "extended", **params) -> dict:
    """The C core's parameter dict (``CoahrsParams`` field names, SI units) for the user-facing
    parameters ``params`` (the names :class:`Observer` takes), validated as :class:`Observer`
    validates them: what a chain of sensors (:func:`coahrs.estimate_chain`) gives each observer."""
    _check_variant(variant)
    if variant == "offline":
        raise ValueError("variant='offline' needs the whole recording; a chain streams 'paper' or 'extended'")
    return _core_params(frame, params, variant)


def _user_message(msg: str) -> str:
    """Say the user-facing name (and unit) of a C field named in a range error."""
    field = msg.split(" ", 1)[0]
    if field.startswith("k_sat[") or field.startswith("k_lin["):
        axis = "head" if field.endswith("[2]") else "incl"
        return f"{field[:5]}_{axis}: {msg}"
    if field == "init_time":
        return f"init_time_s: {msg}"
    for name, (f, factor, kind, _doc) in list(_EXTENDED.items()) + list(_COMMON.items()):
        if kind == "gain":
            continue
        if f == field and factor != 1.0 and factor != 1:
            return f"{name} (as {field} in rad or rad/s): {msg}"
        if f == field:
            return f"{name}: {msg}" if name != field else msg
    return msg


def _vectors(name: str, value, n: int | None = None, dtype=np.float64) -> np.ndarray:
    raw = value if isinstance(value, np.ndarray) else None
    if raw is None:
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError):
            raw = None
    # Complex numbers would lose their imaginary part and None would become NaN: neither is a reading.
    if (raw is None or raw.dtype.kind in "cVMm"
            or (raw.dtype.kind == "O" and any(v is None for v in raw.ravel().tolist()))):
        raise ValueError(f"{name} must be an array of real numbers shaped (N, 3), got {describe(value)}")
    try:
        arr = raw.astype(dtype, copy=False)  # keeps the shape (ascontiguousarray makes a scalar 1-D)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of real numbers shaped (N, 3), got {describe(value)}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must be shaped (N, 3), got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} has {arr.shape[0]} samples but gyr has {n}")
    return np.ascontiguousarray(arr)


def _quat0(value):
    if value is None:
        return None
    try:
        q = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"initial_quat must be 4 numbers [w, x, y, z], got {value!r}") from None
    n = np.linalg.norm(q) if q.shape == (4,) else 0.0
    if q.shape != (4,) or not (np.isfinite(n) and n > 0):
        raise ValueError(f"initial_quat must be a non-zero, finite [w, x, y, z] quaternion, got {value!r}")
    return q


def _initial_bias(value, variant, bias_max):
    """``initial_gyr_bias_dps`` (deg/s, 3 values) as rad/s, or None; a ValueError naming it."""
    if value is None:
        return None
    if isinstance(value, str):
        raise ValueError(f"initial_gyr_bias_dps={value!r}: a streaming Observer cannot look ahead for a still "
                         f"stretch; coahrs.estimate(..., initial_gyr_bias_dps='still') can, or give the bias in deg/s")
    if variant == "paper":
        raise ValueError("initial_gyr_bias_dps belongs to the extended and offline variants (the paper's observer "
                         "has no bias estimate), not to variant='paper'")
    try:
        b = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"initial_gyr_bias_dps must be 3 numbers (deg/s, sensor axes) or 'still', "
                         f"got {describe(value)}") from None
    if b.shape != (3,) or not np.all(np.isfinite(b)):
        raise ValueError(f"initial_gyr_bias_dps must be 3 finite numbers (deg/s, sensor axes) or 'still', "
                         f"got {describe(value)}")
    if np.max(np.abs(np.deg2rad(b))) > bias_max:
        raise ValueError(f"initial_gyr_bias_dps={b.tolist()} exceeds bias_max_dps={np.degrees(bias_max):g}: raise "
                         f"bias_max_dps, or the bias is clamped on the first learning step")
    return np.deg2rad(b)


def _check_variant(variant: str) -> None:
    if not isinstance(variant, str) or variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")


class Observer:
    """Streaming complementary observer: one sample in, the current attitude out.

    Parameters
    ----------
    rate_hz : float, optional
        Nominal sampling rate (Hz); ``update`` uses ``1/rate_hz`` unless given ``dt_s``.
    frame : {"NED", "ENU"}
        Earth frame of the output quaternion.
    variant : {"extended", "paper"}
        Algorithm variant (default ``"extended"``: with gyro-bias estimation, accelerometer
        filtering and magnetic-disturbance rejection); ``"paper"`` is the observer of Fourati et
        al. 2014 as published, to reproduce the paper.
    initial_quat : array_like, optional
        Initial attitude ``[w, x, y, z]`` (sensor → earth). By default the first usable
        accelerometer/magnetometer sample sets it (closed form), so the output is right at once.
        Given, it is a start, not a measurement: the extended variant replaces its heading by the
        fields' (9D; in 6D the heading stays the caller's) and its inclination by the
        accelerometer's within a second or two, whatever its error (the paper variant as published
        corrects it at its gains; ``init_time_s`` adds an initialisation phase).
    initial_gyr_bias_dps : array_like (3,), optional
        The gyroscope's bias (deg/s, sensor axes) to start from, e.g. a previous run's
        :attr:`gyr_bias` or a datasheet calibration (extended variant; within ``bias_max_dps``);
        the estimate goes on learning from it. Default: zero. :meth:`reset` starts from it again.
    dtype : {numpy.float64, numpy.float32}
        Precision of the C core: ``float32`` runs the single-precision build (coahrs._core_f, as
        on a microcontroller's FPU); :meth:`process` then returns float32 ``quat`` and ``gyr_bias``.
        :meth:`update`, :attr:`quat` and :attr:`state` give float64 arrays in both (a float32
        value converts exactly). Default float64.
    **params
        Algorithm parameters (see :func:`default_params` and ``docs/algorithm.md``): ``k_sat``,
        ``k_lin`` (1/s), ``boundary_layer``, ``lma_lambda``, ``lma_alpha``, ``lma_iterations``,
        ``mag_weight``, ``mag_inclination_deg`` and the mounting rotations ``mount_gyr``,
        ``mount_acc``, ``mount_mag``.

    Examples
    --------
    >>> obs = coahrs.Observer(rate_hz=100.0)
    >>> for g, a, m in zip(gyr, acc, mag):
    ...     q = obs.update(g, a, m)
    """

    def __init__(self, rate_hz=None, *, frame: str = "NED", variant: str = "extended", initial_quat=None,
                 initial_gyr_bias_dps=None, dtype=np.float64, **params):
        _check_variant(variant)
        self._dtype, core_observer = _precision(dtype)
        if variant == "offline":
            raise ValueError("variant='offline' uses future samples and needs the whole recording: "
                             "use coahrs.estimate(..., variant='offline'); the streaming Observer runs "
                             "'paper' or 'extended'")
        self._rate_hz = None if rate_hz is None else positive("rate_hz", rate_hz)
        self._dt = None if rate_hz is None else 1.0 / self._rate_hz
        self._frame = frame
        self._variant = variant
        self._user_params = dict(params)
        self._core = core_observer(_core_params(frame, params, variant))
        self._bias = None
        self._initial_bias = _initial_bias(initial_gyr_bias_dps, variant, self._core.params["bias_max"])
        self.reset(initial_quat)

    # -- configuration ---------------------------------------------------------------------
    @property
    def frame(self) -> str:
        """Earth frame of the output ("NED" or "ENU")."""
        return self._frame

    @property
    def rate_hz(self):
        """Nominal sampling rate (Hz), or None."""
        return self._rate_hz

    @property
    def variant(self) -> str:
        return self._variant

    @property
    def dtype(self) -> np.dtype:
        """Precision of the C core (numpy.float64 or numpy.float32)."""
        return self._dtype

    @property
    def params(self) -> dict:
        """The full parameter set in effect (defaults merged with the ones given)."""
        p = default_params(self._variant)
        p.update(self._user_params)
        return p

    # -- processing ------------------------------------------------------------------------
    def _dt_or_default(self, dt_s):
        if dt_s is None:
            if self._dt is None:
                raise ValueError("dt_s is required when the Observer was created without rate_hz")
            return self._dt
        try:
            return float(dt_s)
        except (TypeError, ValueError):
            raise ValueError(f"dt_s must be a number of seconds, got {describe(dt_s)}") from None

    def update(self, gyr, acc, mag=None, dt_s=None) -> np.ndarray:
        """Process one sample and return the attitude ``[w, x, y, z]`` after it (a copy).

        ``gyr`` in rad/s, ``acc`` specific force (m/s²; only its direction is used), ``mag`` in any
        unit or None; ``dt_s`` the time since the previous sample (default ``1/rate_hz``).
        """
        # One call into the binding, which converts any array-like itself (float64/float32 arrays
        # and lists without a NumPy call): the streaming path, timed in bench/speed.py.
        dt = self._dt if dt_s is None and self._dt is not None else self._dt_or_default(dt_s)
        self._flags, quat = self._core.step(gyr, acc, mag, dt)
        return quat

    def process(self, gyr, acc, mag=None, *, dt_s=None, return_flags: bool = False, full_output: bool = False):
        """Process a block of samples, continuing from the current state (chunked processing).

        ``dt_s`` is a scalar or an ``(N,)`` array of time steps (s); default ``1/rate_hz``.
        Returns the ``(N, 4)`` attitudes (and the ``(N,)`` uint32 flags with ``return_flags``), or
        an :class:`Estimate` with ``full_output``.
        """
        g = _vectors("gyr", gyr, dtype=self._dtype)
        n = g.shape[0]
        a = _vectors("acc", acc, n, self._dtype)
        m = None if mag is None else _vectors("mag", mag, n, self._dtype)
        dt_arr = None
        dt_fixed = 0.0
        if dt_s is None or np.ndim(dt_s) == 0:
            dt_fixed = self._dt_or_default(dt_s)
        else:
            try:
                dt_arr = np.ascontiguousarray(dt_s, dtype=self._dtype)
            except (TypeError, ValueError):
                raise ValueError(f"dt_s must be a scalar or an array of seconds, got {describe(dt_s)}") from None
            if dt_arr.shape != (n,):
                raise ValueError(f"dt_s must be a scalar or shaped ({n},), got shape {dt_arr.shape}")
        quat, flags, bias = self._core.update_batch(g, a, m, dt_arr, dt_fixed)
        if n:
            self._flags = int(flags[-1])
        if full_output:
            return Estimate(quat, flags, bias, a, self._frame, mag_hard_iron=self.mag_hard_iron)
        return (quat, flags) if return_flags else quat

    def reset(self, initial_quat=None) -> None:
        """Forget the state; start again from ``initial_quat`` or from the next usable sample."""
        self._initial_quat = _quat0(initial_quat)
        self._core.reset(self._initial_quat)
        if self._initial_bias is not None:
            # both bias filters start there (the wide prior's too: bias.h), so a given bias is not
            # taken for a prior that the data contradict
            self._core.set_state({"gyr_bias": self._initial_bias, "bias_wide_gyr": self._initial_bias})
        self._flags = 0

    @property
    def quat(self) -> np.ndarray:
        """Current attitude ``[w, x, y, z]``, sensor → earth."""
        return self._core.quat

    @property
    def gyr_bias(self) -> np.ndarray:
        """Current gyroscope-bias estimate (rad/s, body axes; zero in paper mode)."""
        return np.asarray(self._core.get_state()["gyr_bias"], dtype=float)

    @property
    def mag_hard_iron(self) -> np.ndarray:
        """Hard-iron offset subtracted from the magnetometer (its unit, body axes; zero unless
        ``mag_hard_iron_tracking`` is on and the fit has been adopted)."""
        return np.asarray(self._core.get_state()["mag_hard_iron"], dtype=float)

    @property
    def flags(self) -> int:
        """COAHRS flag bits of the last sample (see ``coahrs.FLAG_*``)."""
        return self._flags

    @property
    def diagnostics(self) -> dict:
        """Error quaternion of the last corrected sample and its flags."""
        return self._core.diagnostics()

    # -- state -----------------------------------------------------------------------------
    @property
    def state(self) -> dict:
        """Everything that changes from sample to sample, as plain numbers and arrays.

        Assigning a saved state back resumes exactly (bit for bit) where it was taken.
        """
        s = self._core.get_state()
        s["flags"] = self._flags
        return s

    @state.setter
    def state(self, value: dict) -> None:
        if not isinstance(value, dict):
            raise ValueError(f"state must be a dict as returned by Observer.state, got {type(value).__name__}")
        value = dict(value)
        flags = int(value.pop("flags", 0))
        try:
            self._core.set_state(value)
        except (KeyError, TypeError) as exc:
            raise ValueError(f"state is missing or has a malformed field: {exc}") from None
        self._flags = flags

    def __getstate__(self) -> dict[str, Any]:
        return {
            "rate_hz": self._rate_hz,
            "frame": self._frame,
            "variant": self._variant,
            "params": self._user_params,
            "initial_quat": self._initial_quat,
            "dtype": self._dtype.name,
            "state": self.state,
        }

    def __setstate__(self, d: dict) -> None:
        self.__init__(d["rate_hz"], frame=d["frame"], variant=d["variant"], initial_quat=d["initial_quat"],
                      dtype=d.get("dtype", "float64"), **d["params"])
        self.state = d["state"]

    def __repr__(self) -> str:
        return f"Observer(rate_hz={self._rate_hz!r}, frame={self._frame!r}, variant={self._variant!r})"


def _dt_from_timestamps(timestamps_s, n: int) -> np.ndarray:
    try:
        t = np.asarray(timestamps_s, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"timestamps_s must be an array of numbers (s), got {describe(timestamps_s)}") from None
    if t.shape != (n,):
        raise ValueError(f"timestamps_s must be shaped ({n},) like gyr, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"timestamps_s[{i}] is not finite: {t[i]!r}")
    return time_steps(t)


def time_steps(t_s, *, t_before=None) -> np.ndarray:
    """Per-sample time steps (s) of timestamps ``t_s``: ``dt[i] = t[i] − t[i−1]``.

    ``dt[0]`` is ``t[0] − t_before`` when the sample before is known (a chunk of a longer
    recording); otherwise the first interval, ``dt[1]``, is the best guess of the time sample 0
    covers (it is only integrated when an initial attitude is given), and 0 for a lone sample.
    """
    t = np.asarray(t_s, dtype=np.float64)
    dt = np.empty(t.shape[0])
    if t.shape[0] == 0:
        return dt
    dt[1:] = np.diff(t)
    if t_before is not None:
        dt[0] = t[0] - t_before
    else:
        dt[0] = dt[1] if t.shape[0] > 1 else 0.0
    return dt


class Estimate:
    """Everything :func:`estimate` knows about each sample (``full_output=True``).

    Attributes
    ----------
    quat : ndarray, shape (N, 4)
        ``[w, x, y, z]`` sensor → earth.
    flags : ndarray, shape (N,), uint32
        ``coahrs.FLAG_*`` bits per sample.
    gyr_bias : ndarray, shape (N, 3)
        Gyroscope bias in effect after each sample (rad/s, sensor axes; zero in paper mode).
    mag_hard_iron : ndarray, shape (3,)
        Hard-iron offset tracked online, at the end of the recording (magnetometer unit, body
        axes; zero unless ``mag_hard_iron_tracking`` is on and its fit was adopted).
    frame : str
        Earth frame of ``quat``.
    """

    def __init__(self, quat, flags, gyr_bias, acc, frame, mag_hard_iron=None):
        self.quat = quat
        self.flags = flags
        self.gyr_bias = gyr_bias
        self.mag_hard_iron = np.zeros(3) if mag_hard_iron is None else np.asarray(mag_hard_iron, dtype=float)
        self.frame = frame
        self._acc = acc

    def _flag(self, bit) -> np.ndarray:
        return (self.flags & np.uint32(bit)) != 0

    @property
    def rest(self) -> np.ndarray:
        """Samples detected at rest (bool, (N,))."""
        return self._flag(_core.FLAG_REST)

    @property
    def acc_disturbed(self) -> np.ndarray:
        """Samples whose accelerometer was rejected (bool, (N,))."""
        return self._flag(_core.FLAG_ACC_DISTURBED)

    @property
    def mag_disturbed(self) -> np.ndarray:
        """Samples whose magnetometer departed from the learned field: no heading correction (bool, (N,))."""
        return self._flag(_core.FLAG_MAG_DISTURBED)

    def linear_acceleration(self, in_frame: str = "earth", *, gravity_m_s2: float = 9.80665) -> np.ndarray:
        """Dynamic (linear) acceleration (m/s², the accelerometer in m/s²), ``"earth"`` or ``"sensor"`` axes.

        The specific force minus gravity as the estimated attitude places it; biologging's dynamic
        body acceleration from the orientation (see :mod:`coahrs.motion` for ODBA/VeDBA).
        """
        from .motion import linear_acceleration

        return linear_acceleration(self.quat, self._acc, frame=self.frame, in_frame=in_frame,
                                   gravity_m_s2=gravity_m_s2)

    def __len__(self) -> int:
        return self.quat.shape[0]

    def __repr__(self) -> str:
        return f"Estimate(n={len(self)}, frame={self.frame!r})"


def _average_quat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The normalised mean of two attitude sequences, sign-aligned row by row (the chordal mean)."""
    sign = np.where(np.sum(a * b, axis=1, keepdims=True) < 0.0, -1.0, 1.0)
    m = a + sign * b
    return m / np.linalg.norm(m, axis=1, keepdims=True)


def _negate_rates(state: dict) -> dict:
    """A saved state for running time backwards: the gyro reads −ω, so its bias is −b (the wide
    prior's filter's too, the rest's marks, and the bias filter's low-passed R b̂ is −LP(R b̂))."""
    st = dict(state)
    for key in ("gyr_bias", "bias_wide_gyr", "bias_back_gyr", "bias_mark_gyr", "rest_gyr_lp", "bias_rb_lp"):
        st[key] = -np.asarray(st[key], dtype=float)
    return st


def _offline(rate_hz, dt, g, a, m, frame, initial_quat, params, dtype=np.float64, initial_gyr_bias_dps=None) -> Estimate:
    """Forward, backward and forward again; the last two averaged.

    The first pass only warms the state up (bias, learned field, filters), so that the backward
    pass starts converged at the end of the recording and hands a converged state back to the
    final forward pass. Each causal pass lags the truth in its own direction of time; their
    average cancels that lag to first order, which no causal filter can.
    """
    n = g.shape[0]
    if dt is None:
        dt = np.full(n, 1.0 / rate_hz)
    obs = Observer(None, frame=frame, variant="extended", initial_quat=initial_quat,
                   initial_gyr_bias_dps=initial_gyr_bias_dps, dtype=dtype, **params)
    obs.process(g, a, m, dt_s=dt)
    if n == 0:
        return Estimate(np.empty((0, 4), obs.dtype), np.empty(0, np.uint32), np.empty((0, 3), obs.dtype), a, frame)
    # Backwards, sample j is original k = n-1-j and is reached from k+1 by −ω[k+1] over dt[k+1];
    # the first backward sample is where the state already is (no rotation).
    g_b = np.empty_like(g)
    g_b[0] = 0.0
    g_b[1:] = -g[:0:-1]
    dt_b = np.empty_like(dt)
    dt_b[0] = dt[-1]
    dt_b[1:] = dt[:0:-1]
    obs.state = _negate_rates(obs.state)
    back = obs.process(g_b, a[::-1], None if m is None else m[::-1], dt_s=dt_b, full_output=True)
    obs.state = _negate_rates(obs.state)
    g_f = g.copy()
    g_f[0] = 0.0
    fwd = obs.process(g_f, a, m, dt_s=dt, full_output=True)
    quat = _average_quat(fwd.quat, back.quat[::-1]).astype(obs.dtype, copy=False)
    bias = 0.5 * (fwd.gyr_bias - back.gyr_bias[::-1])
    flags = fwd.flags | back.flags[::-1]
    return Estimate(quat, flags, bias, a, frame, mag_hard_iron=fwd.mag_hard_iron)


def estimate(gyr, acc, mag=None, *, rate_hz=None, timestamps_s=None, frame: str = "NED",
             variant: str = "extended", initial_quat=None, initial_gyr_bias_dps=None, return_flags: bool = False,
             full_output: bool = False, mag_calibration=None, dtype=np.float64, **params):
    """Estimate the attitude over a whole recording (the batch loop runs in C, GIL released).

    Parameters
    ----------
    gyr : array_like, shape (N, 3)
        Angular rate (rad/s) in sensor axes.
    acc : array_like, shape (N, 3)
        Specific force (m/s²; at rest the axis pointing up reads +9.81). The observer uses its
        direction (and, in the extended variant, its norm relative to the one learned at rest).
    mag : array_like, shape (N, 3), optional
        Magnetic field (any unit). ``None`` runs without magnetometer (6D): inclination from the
        accelerometer, heading from the gyroscope only.
    rate_hz : float, optional
        Fixed sampling rate (Hz). Give exactly one of ``rate_hz`` and ``timestamps_s``.
    timestamps_s : array_like, shape (N,), optional
        Per-sample time (s); the observer uses ``dt = t[i] − t[i−1]``.
    frame : {"NED", "ENU"}
        Earth frame of the output.
    variant : {"extended", "paper", "offline"}
        ``extended`` (the default): with gyro-bias estimation, accelerometer filtering and
        magnetic-disturbance rejection. ``paper``: Fourati et al. 2014 as published (to reproduce
        the paper). ``offline``: the extended
        observer forward and backward over the whole recording, averaged (see ``docs/algorithm.md``).
    initial_quat : array_like, optional
        Initial attitude, a start (see :class:`Observer`); by default the first usable
        accelerometer/magnetometer sample sets it.
    initial_gyr_bias_dps : array_like (3,) or "still", optional
        The gyroscope's bias to start from (deg/s, sensor axes; extended and offline variants), or
        ``"still"``: the mean rate over the first still stretch of at least 1 s within the first
        10 s (:func:`coahrs.gyro_bias.still_gyr_bias`; a ValueError when there is none). Default:
        zero, learned at rest and in motion.
    return_flags : bool
        Also return the per-sample ``uint32`` flag bits (``coahrs.FLAG_*``).
    full_output : bool
        Return an :class:`Estimate` (attitude, flags, gyro bias, rest and disturbance flags,
        linear acceleration) instead of the bare quaternions.
    mag_calibration : MagCalibration, path or dict, optional
        Hard/soft-iron calibration (``coahrs calibrate-mag``) applied to ``mag`` first.
    dtype : {numpy.float64, numpy.float32}
        Precision of the C core that runs, and dtype of the outputs ``quat`` and ``gyr_bias``.
        ``float32`` runs the single-precision build of the same C code (coahrs._core_f, what a
        microcontroller runs); the inputs are rounded to float32 first. Default float64.
    **params
        Algorithm parameters, see :func:`default_params` and :class:`Observer`.

    Returns
    -------
    quat : ndarray, shape (N, 4)
        ``[w, x, y, z]`` sensor → earth quaternions, of ``dtype`` (float64 by default; and
        ``flags``, uint32, with ``return_flags``; an :class:`Estimate` with ``full_output``).
    """
    if (rate_hz is None) == (timestamps_s is None):
        raise ValueError("give exactly one of rate_hz and timestamps_s")
    _check_variant(variant)
    dtype, _ = _precision(dtype)
    g = _vectors("gyr", gyr, dtype=dtype)
    a = _vectors("acc", acc, g.shape[0], dtype)
    m = None if mag is None else _vectors("mag", mag, g.shape[0], dtype)
    if mag_calibration is not None:
        if m is None:
            raise ValueError("mag_calibration was given but mag is None")
        from .calibration import as_calibration

        m = np.ascontiguousarray(as_calibration(mag_calibration).apply(m), dtype=dtype)
    dt = None
    if rate_hz is None:
        dt = _dt_from_timestamps(timestamps_s, g.shape[0])
    else:
        rate_hz = positive("rate_hz", rate_hz)
    if isinstance(initial_gyr_bias_dps, str):
        if initial_gyr_bias_dps != "still":
            raise ValueError(f"initial_gyr_bias_dps must be 3 numbers (deg/s), 'still' or None, got "
                             f"{initial_gyr_bias_dps!r}")
        if variant == "paper":
            _initial_bias([0.0, 0.0, 0.0], variant, 1.0)  # the paper variant's message
        rate = rate_hz if rate_hz is not None else 1.0 / float(np.median(dt[1:])) if g.shape[0] > 1 else 1.0
        try:
            initial_gyr_bias_dps = np.degrees(still_gyr_bias(g, a, rate_hz=rate))
        except ValueError as exc:
            raise ValueError(f"initial_gyr_bias_dps='still': {exc}") from None
    if variant == "offline":
        _core_params(frame, params, variant)  # validate before any work
        est = _offline(rate_hz, dt, g, a, m, frame, _quat0(initial_quat), params, dtype, initial_gyr_bias_dps)
    else:
        obs = Observer(rate_hz, frame=frame, variant=variant, initial_quat=initial_quat,
                       initial_gyr_bias_dps=initial_gyr_bias_dps, dtype=dtype, **params)
        est = obs.process(g, a, m, dt_s=dt, full_output=True)
    if full_output:
        return est
    return (est.quat, est.flags) if return_flags else est.quat


#: Keys of a recording given as a dict to :func:`estimate_many`.
_RECORDING_KEYS = ("gyr", "acc", "mag", "rate_hz", "timestamps_s")


def _recording_args(i: int, rec) -> dict:
    """The data and timing of ``recordings[i]`` as keyword arguments of :func:`estimate`."""
    where = f"recordings[{i}]"
    if isinstance(rec, dict):
        unknown = sorted(str(k) for k in rec if k not in _RECORDING_KEYS)
        if unknown:
            raise ValueError(f"{where} has unknown key {unknown[0]!r}; a recording dict has the keys "
                             f"{', '.join(_RECORDING_KEYS)}")
        missing = [k for k in ("gyr", "acc") if k not in rec]
        if missing:
            raise ValueError(f"{where} lacks the key {missing[0]!r} (a recording dict needs gyr and acc)")
        args = {k: rec[k] for k in _RECORDING_KEYS if k in rec}
    elif isinstance(rec, (tuple, list)):
        if not 2 <= len(rec) <= 4:
            raise ValueError(f"{where} must be (gyr, acc), (gyr, acc, mag) or (gyr, acc, mag, rate_hz or "
                             f"timestamps_s), got a {type(rec).__name__} of {len(rec)} items")
        args = dict(zip(("gyr", "acc", "mag"), rec[:3]))
        if len(rec) == 4:
            timing = rec[3]
            if np.ndim(timing) == 0:
                args["rate_hz"] = timing
            else:
                args["timestamps_s"] = timing
    elif hasattr(rec, "gyr") and hasattr(rec, "acc"):  # coahrs.io.Recording and look-alikes
        args = {"gyr": rec.gyr, "acc": rec.acc, "mag": getattr(rec, "mag", None)}
        if getattr(rec, "rate_hz", None) is not None:
            args["rate_hz"] = rec.rate_hz
    else:
        raise ValueError(f"{where} must be a dict (gyr, acc, mag, rate_hz or timestamps_s), a tuple "
                         f"(gyr, acc[, mag[, rate_hz or timestamps_s]]) or a Recording, got {type(rec).__name__}")
    if "rate_hz" in args and "timestamps_s" in args:
        raise ValueError(f"{where} gives both rate_hz and timestamps_s; give one")
    return args


def estimate_many(recordings, *, threads=None, errors: str = "raise", **kwargs) -> list:
    """Run :func:`estimate` on many recordings at once, in threads (the C loops release the GIL).

    Parameters
    ----------
    recordings : sequence
        The recordings, each one of

        - a dict with the keys ``gyr``, ``acc`` (required), ``mag``, and ``rate_hz`` or
          ``timestamps_s`` (each as in :func:`estimate`);
        - a tuple ``(gyr, acc)``, ``(gyr, acc, mag)`` or ``(gyr, acc, mag, timing)``, where
          ``timing`` is a number (``rate_hz``) or an array (``timestamps_s``); ``mag`` may be None;
        - an object with the attributes ``gyr``, ``acc``, ``mag`` and ``rate_hz``, such as a
          :class:`coahrs.io.Recording` (its fixed ``rate_hz`` is used; for its time stamps pass
          ``dict(gyr=r.gyr, acc=r.acc, mag=r.mag, timestamps_s=r.t_s)``).
    threads : int, optional
        Worker threads; default ``os.cpu_count()``, never more than there are recordings. ``1``
        runs the recordings one after the other in the calling thread.
    errors : {"raise", "return"}
        ``"raise"``: if a recording fails, the recordings not yet started are skipped and the
        error of the first failed recording (lowest index) is raised, its message starting with
        ``recordings[i]:`` (a ValueError for invalid input; other errors as RuntimeError), chained
        to the original. ``"return"``: every recording is processed and a failed one's place in
        the result holds that exception instead of a result.
    **kwargs
        Keyword arguments of :func:`estimate`, the same for every recording: ``rate_hz`` (or
        ``timestamps_s``), ``frame``, ``variant``, ``initial_quat``, ``return_flags``,
        ``full_output``, ``mag_calibration``, ``dtype`` and the algorithm parameters. A recording's
        own ``rate_hz`` or ``timestamps_s`` replaces the shared ones.

    Returns
    -------
    list
        One entry per recording, in input order: what :func:`estimate` returns for it with these
        arguments — bit for bit, since each recording runs the same code on its own observer.

    Raises
    ------
    ValueError
        ``recordings``, ``threads`` or ``errors`` is malformed, a recording has the wrong form
        (checked for all of them before any work starts), or, with ``errors="raise"``, a
        recording's data or an argument is invalid.

    Examples
    --------
    >>> recs = [coahrs.io.read_broad(p) for p in sorted(Path("broad").glob("*.hdf5"))]
    >>> quats = coahrs.estimate_many(recs, threads=2, frame="ENU", variant="extended")
    """
    if isinstance(recordings, (dict, np.ndarray, str, bytes)) or not hasattr(recordings, "__iter__"):
        raise ValueError(f"recordings must be a list of recordings (dicts, tuples or Recording objects), got "
                         f"{type(recordings).__name__}; wrap a single recording in a list")
    recordings = list(recordings)
    if threads is None:
        threads = os.cpu_count() or 1
    elif isinstance(threads, bool) or not isinstance(threads, numbers.Integral) or threads < 1:
        raise ValueError(f"threads must be a positive integer or None, got {threads!r}")
    if errors not in ("raise", "return"):
        raise ValueError(f"errors must be 'raise' or 'return', got {errors!r}")
    for key in ("gyr", "acc", "mag"):
        if key in kwargs:
            raise ValueError(f"{key} belongs in each recording, not in the shared arguments of estimate_many")
    jobs = [_recording_args(i, rec) for i, rec in enumerate(recordings)]
    shared = dict(kwargs)

    def run(i: int):
        args = dict(shared)
        if "rate_hz" in jobs[i] or "timestamps_s" in jobs[i]:
            args.pop("rate_hz", None)
            args.pop("timestamps_s", None)
        args.update(jobs[i])
        try:
            return estimate(args.pop("gyr"), args.pop("acc"), args.pop("mag", None), **args)
        except Exception as exc:  # noqa: BLE001 - reported per recording below
            cls = ValueError if isinstance(exc, ValueError) else RuntimeError
            wrapped = cls(f"recordings[{i}]: {exc}")
            wrapped.__cause__ = exc
            wrapped.index = i
            return wrapped

    results: list = []
    threads = max(1, min(int(threads), len(jobs)))
    # Results are collected in input order, so the first failure met is the lowest failed index.
    if threads == 1:
        for i in range(len(jobs)):
            results.append(run(i))
            if errors == "raise" and isinstance(results[i], Exception):
                raise results[i] from results[i].__cause__
    else:
        with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="coahrs") as pool:
            futures = [pool.submit(run, i) for i in range(len(jobs))]
            for i, fut in enumerate(futures):
                results.append(fut.result())
                if errors == "raise" and isinstance(results[i], Exception):
                    for later in futures[i + 1:]:
                        later.cancel()  # those not started; the running ones finish first
                    raise results[i] from results[i].__cause__
    return results
