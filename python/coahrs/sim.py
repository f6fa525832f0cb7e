"""Simulated MARG recordings (gyroscope, accelerometer, magnetometer) with exact ground truth.

The paper's own data (an Xsens MTi on an ABB IRB 2400 robot, an MTi-G on human limbs) is not
public, so the claims of Fourati et al. (2014) are reproduced on simulated data of the same kind.
This module provides

* trajectory generators defined analytically in continuous time (:func:`random_rotation`,
  :func:`robot_path`, :func:`human_segment`, :func:`stationary`), so that one seed gives the same
  physical motion at any sampling rate;
* a sensor error model, :class:`SensorModel`, whose defaults are those of the MTi / MTi-G
  (2008–2012 generation) that the paper used at 100 Hz;
* :func:`simulate`, which turns a :class:`Trajectory` into a :class:`Marg` recording, and
  :func:`make_recording`, which does both steps at once;
* scenario building blocks: :func:`with_rest` (hold the sensor still before/after a motion),
  :func:`add_linear_acceleration` (a constant push in a time window: a vehicle, a lift, a tap) and
  :func:`add_mag_disturbance` (an extra field in sensor or earth axes in a time window: a magnet).

Conventions (project-wide, see ``docs/conventions.md``)
-------------------------------------------------------
* Quaternions are Hamilton, scalar first ``[w, x, y, z]``; ``q`` rotates sensor (body) coordinates
  into earth coordinates, ``v_N = q ⊗ v_B ⊗ q*``.
* Earth frame ``"NED"`` (x north, y east, z down) or ``"ENU"`` (x east, y north, z up).
* Gyroscope in rad/s, body frame.
* Accelerometer in m/s², *specific force*: ``acc_B = R(q)ᵀ (a_lin_N − g_N)`` with the gravitational
  acceleration ``g_N = [0, 0, +g]`` (NED) or ``[0, 0, −g]`` (ENU); at rest an axis pointing up reads
  ``+g``.  (The paper writes ``g = [0 0 9.81]`` in NED for the *measured* vector, which taken
  literally has the opposite sign; real MTi data is specific force.)
* Magnetic field with inclination (dip) ``θ`` (positive below the horizontal) and zero declination:
  NED ``m = B [cos θ, 0, sin θ]``, ENU ``m = B [0, cos θ, −sin θ]``; ``mag_B = R(q)ᵀ m``.

The true gyroscope samples follow the zero-order hold that the filter's prediction step uses:
``quat[i] = quat[i-1] ⊗ exp(½ gyr[i] Δt)``, i.e. sample ``i`` is the constant rate that carries the
attitude exactly from ``t[i-1]`` to ``t[i]``.  A noise-free simulation therefore lets a gyro-only
integration reproduce the truth to round-off, which isolates the filter's own errors in tests.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional, Union

import numpy as np

from .arguments import non_negative, positive
from .frames import frame_matrix, frame_quaternion
from .magnetic import mag_reference
from .quaternion import (
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_normalize,
    quat_rotate,
    quat_to_rotvec,
)

__all__ = [
    "FRAMES",
    "Q_NED_TO_ENU",
    "Trajectory",
    "SensorModel",
    "Marg",
    "gravity_vector",
    "magnetic_field_vector",
    "stationary",
    "random_rotation",
    "robot_path",
    "human_segment",
    "swing",
    "simulate",
    "make_recording",
    "trajectory_from_attitude",
    "time_axis",
    "rotation_chain",
    "with_rest",
    "add_linear_acceleration",
    "add_mag_disturbance",
]

FRAMES = ("NED", "ENU")

#: Rotation by π about (x+y)/√2: maps NED coordinates (n, e, d) to ENU coordinates (e, n, −d).
#: ``q_ENU = Q_NED_TO_ENU ⊗ q_NED`` for the same physical sensor attitude.
Q_NED_TO_ENU = frame_quaternion("NED", "ENU")

# The same coordinate change as a matrix; it is symmetric and its own inverse.
_R_NED_TO_ENU = frame_matrix("NED", "ENU")

SeedLike = Union[None, int, np.random.SeedSequence, np.random.Generator]


# ----------------------------------------------------------------------------------------------
# Argument checking: every public entry point raises ValueError naming the argument and value.
# ----------------------------------------------------------------------------------------------


def _check_frame(frame) -> str:
    if not isinstance(frame, str) or frame.upper() not in FRAMES:
        raise ValueError(f"frame must be 'NED' or 'ENU', got frame={frame!r}")
    return frame.upper()


def _check_range(name: str, value, *, lo: float = 0.0) -> tuple[float, float]:
    """A ``(low, high)`` pair with ``lo <= low <= high``, both finite."""
    try:
        a, b = (float(x) for x in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (low, high) pair, got {name}={value!r}") from None
    if not (np.isfinite(a) and np.isfinite(b)) or a < lo or b < a:
        raise ValueError(f"{name} must satisfy {lo} <= low <= high (finite), got {name}={value!r}")
    return a, b


def _check_int(name: str, value, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {name}={value!r}")
    return int(value)


def time_axis(duration_s, rate_hz) -> np.ndarray:
    """Sample times ``i / rate_hz`` of a recording of ``duration_s`` (``floor(duration_s · rate_hz)
    + 1`` samples, at least two); a ValueError naming the argument otherwise."""
    duration_s = positive("duration_s", duration_s)
    rate_hz = positive("rate_hz", rate_hz)
    # The small epsilon keeps e.g. 0.3 s × 100 Hz (= 29.999…) at 31 samples, not 30.
    n = int(np.floor(duration_s * rate_hz + 1e-9)) + 1
    if n < 2:
        raise ValueError(
            f"need at least two samples: duration_s={duration_s!r} is shorter than one sample "
            f"period at rate_hz={rate_hz!r}"
        )
    # i / rate (not i * dt) so that a common instant is the same double at every rate.
    return np.arange(n) / rate_hz


# ----------------------------------------------------------------------------------------------
# Earth-frame reference vectors
# ----------------------------------------------------------------------------------------------


def gravity_vector(frame: str = "NED", gravity_mps2: float = 9.81) -> np.ndarray:
    """Gravitational acceleration ``g_N`` in the earth frame (m/s²).

    NED: ``[0, 0, +g]`` (gravity points down); ENU: ``[0, 0, −g]``.  An accelerometer at rest
    reads ``R(q)ᵀ (−g_N)``, i.e. ``+g`` on an axis that points up.
    """
    frame = _check_frame(frame)
    g = positive("gravity_mps2", gravity_mps2)
    return np.array([0.0, 0.0, g if frame == "NED" else -g])


def magnetic_field_vector(frame: str = "NED", field_norm: float = 0.5, inclination_deg: float = 60.0) -> np.ndarray:
    """Earth magnetic field ``m`` in the earth frame, zero declination (paper eq. 16).

    Parameters
    ----------
    frame : {"NED", "ENU"}
    field_norm : float
        ``‖m‖`` in whatever unit the magnetometer reports (default 0.5 Gauss, the paper's value).
    inclination_deg : float
        Dip angle θ in degrees, in [−90, 90]; positive when the field points below the horizontal
        (northern hemisphere).  The paper uses 60°.

    Returns
    -------
    ndarray, shape (3,)
        NED ``B [cos θ, 0, sin θ]`` or ENU ``B [0, cos θ, −sin θ]``.
    """
    frame = _check_frame(frame)
    b = positive("field_norm", field_norm)
    return b * mag_reference(inclination_deg, frame=frame)


# ----------------------------------------------------------------------------------------------
# Trajectory
# ----------------------------------------------------------------------------------------------


@dataclass
class Trajectory:
    """Ground-truth motion of a sensor, sampled at a constant rate.

    Attributes
    ----------
    t_s : ndarray, shape (N,)
        Sample times in s, ``t_s[i] = i / rate_hz``.
    quat : ndarray, shape (N, 4)
        True attitude, sensor → earth, ``[w, x, y, z]``; consecutive samples have
        ``dot(quat[i], quat[i-1]) >= 0`` (no sign flips).
    gyr : ndarray, shape (N, 3)
        True body angular rate in rad/s under a zero-order hold: ``quat[i] = quat[i-1] ⊗
        quat_from_rotvec(gyr[i] · Δt)`` holds to round-off; ``gyr[0] = gyr[1]``.
    acc_lin : ndarray, shape (N, 3)
        Linear acceleration of the sensor in the earth frame, m/s² (second derivative of ``pos``,
        computed analytically).
    pos : ndarray, shape (N, 3)
        Sensor position in the earth frame, m.
    rate_hz : float
        Sampling rate in Hz.
    frame : {"NED", "ENU"}
        Earth frame of ``quat``, ``acc_lin`` and ``pos``.
    """

    t_s: np.ndarray
    quat: np.ndarray
    gyr: np.ndarray
    acc_lin: np.ndarray
    pos: np.ndarray
    rate_hz: float
    frame: str = "NED"

    def __post_init__(self):
        self.frame = _check_frame(self.frame)
        self.rate_hz = positive("rate_hz", self.rate_hz)
        self.t_s = np.asarray(self.t_s, dtype=float)
        n = self.t_s.shape[0] if self.t_s.ndim == 1 else -1
        if n < 2:
            raise ValueError(f"t_s must be a 1-D array of at least 2 samples, got shape {self.t_s.shape}")
        for name, width in (("quat", 4), ("gyr", 3), ("acc_lin", 3), ("pos", 3)):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (n, width):
                raise ValueError(f"{name} must have shape ({n}, {width}), got {name}.shape={arr.shape}")
            setattr(self, name, arr)

    def __len__(self) -> int:
        return self.t_s.shape[0]

    @property
    def dt_s(self) -> float:
        """Sample period in s."""
        return 1.0 / self.rate_hz

    def to_frame(self, frame: str) -> "Trajectory":
        """The same physical motion expressed in another earth frame.

        ``quat`` becomes ``Q_NED_TO_ENU ⊗ quat`` (or its inverse), ``pos`` and ``acc_lin`` are
        re-expressed; the body-frame ``gyr`` is unchanged, so every sensor signal is identical.
        """
        frame = _check_frame(frame)
        if frame == self.frame:
            return self
        # NED→ENU uses q_T, ENU→NED uses q_T* (= −q_T, the same rotation) so that a round trip
        # returns the original quaternion exactly instead of its negative.
        qt = Q_NED_TO_ENU if frame == "ENU" else quat_conj(Q_NED_TO_ENU)
        return replace(
            self,
            quat=quat_mul(qt, self.quat),
            acc_lin=self.acc_lin @ _R_NED_TO_ENU.T,
            pos=self.pos @ _R_NED_TO_ENU.T,
            gyr=self.gyr.copy(),
            frame=frame,
        )


def _sign_continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs so that consecutive quaternions have a non-negative dot product."""
    d = np.einsum("ij,ij->i", q[1:], q[:-1])
    flips = np.concatenate([[1.0], np.where(d < 0.0, -1.0, 1.0)])
    return q * np.cumprod(flips)[:, None]


def _zoh_rates(q: np.ndarray, rate_hz: float) -> np.ndarray:
    """Body rates that carry ``q[i-1]`` exactly onto ``q[i]`` (gyro sample convention)."""
    gyr = np.empty((q.shape[0], 3))
    gyr[1:] = quat_to_rotvec(quat_mul(quat_conj(q[:-1]), q[1:])) * rate_hz
    gyr[0] = gyr[1]
    return gyr


def trajectory_from_attitude(t_s, quat, acc_lin, pos, rate_hz, frame="NED") -> Trajectory:
    """A :class:`Trajectory` from sampled attitudes, with the gyroscope's zero-order-hold rates.

    The attitudes are normalised and their signs made continuous (``dot(q[i], q[i-1]) >= 0``);
    ``gyr[i]`` is the constant body rate that carries ``quat[i-1]`` exactly onto ``quat[i]``
    (``gyr[0] = gyr[1]``), so that integrating it reproduces the attitudes to round-off. This is
    how every generator of this module, and :mod:`coahrs.body.sim_chain`, turns a motion into a
    trajectory.

    Parameters
    ----------
    t_s : array_like (N,)
    quat : array_like (N, 4)
        Sensor → ``frame`` attitudes.
    acc_lin, pos : array_like (N, 3)
        Linear acceleration (m/s²) and position (m) of the sensor in ``frame``.
    rate_hz : float
    frame : {"NED", "ENU"}
        The frame the arrays are written in (no conversion is made).
    """
    q = _sign_continuous(quat_normalize(np.asarray(quat, dtype=float)))
    return Trajectory(t_s=t_s, quat=q, gyr=_zoh_rates(q, rate_hz), acc_lin=acc_lin, pos=pos,
                      rate_hz=rate_hz, frame=frame)


def _finish(t, q, acc_lin, pos, rate_hz, frame) -> Trajectory:
    """Common tail of the generators: normalise, fix signs, derive gyro, convert frame.

    The motion is always built in NED and converted afterwards, so the random draws, and hence
    the physical motion, do not depend on the frame asked for.
    """
    return trajectory_from_attitude(t, q, acc_lin, pos, rate_hz, "NED").to_frame(frame)


def _random_quat(rng: np.random.Generator) -> np.ndarray:
    """Uniformly distributed attitude (a normalised 4-D Gaussian is uniform on SO(3))."""
    q = rng.standard_normal(4)
    return q / np.linalg.norm(q)


def _random_unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def _start_quat(start_quat, rng, frame) -> np.ndarray:
    """Start attitude as sensor → NED (the frame the motion is built in).

    ``start_quat`` is given in the caller's ``frame``.  A random attitude is drawn even when one
    is given, so that the rest of the motion does not change with it.
    """
    q_rand = _random_quat(rng)
    if start_quat is None:
        return q_rand
    q = np.asarray(start_quat, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) == 0.0:
        raise ValueError(f"start_quat must be a finite non-zero [w, x, y, z], got start_quat={start_quat!r}")
    q = q / np.linalg.norm(q)
    return q if frame == "NED" else quat_mul(quat_conj(Q_NED_TO_ENU), q)


def rotation_chain(axes, phi, dphi, ddphi):
    """Attitude, angular velocity and angular acceleration of ``exp(φ1 a1) ⊗ exp(φ2 a2) ⊗ …``.

    Intrinsic rotations about fixed unit axes ``a_k``, each written in the frame left by the
    rotations before it (``np.eye(3)``: about x, then the new y, then the new z). With ``a_k'`` the
    k-th axis after the first k−1 rotations (in the chain's base frame), the angular velocity in
    the base frame is ``Ω = Σ a_k' φ̇_k`` and, since ``ȧ_k' = Ω_{<k} × a_k'``, its derivative is
    ``Ω̇ = Σ (a_k' φ̈_k + φ̇_k Ω_{<k} × a_k')``; all are exact, no numerical differentiation.

    Parameters
    ----------
    axes : array_like, shape (K, 3)
        Unit axes.
    phi, dphi, ddphi : ndarray, shape (N, K)
        The K angles (rad) and their first and second time derivatives.

    Returns
    -------
    q : (N, 4), omega : (N, 3), domega : (N, 3)
        ``omega`` and ``domega`` are expressed in the base frame of the chain.
    """
    axes = np.asarray(axes, dtype=float)
    n = phi.shape[0]
    half = 0.5 * phi
    omega = np.zeros((n, 3))
    domega = np.zeros((n, 3))
    q = None
    for k, axis in enumerate(axes):
        a = np.broadcast_to(axis, (n, 3)) if q is None else quat_rotate(q, axis)
        domega += a * ddphi[:, k : k + 1] + dphi[:, k : k + 1] * np.cross(omega, a)
        omega = omega + a * dphi[:, k : k + 1]
        qk = np.concatenate([np.cos(half[:, k : k + 1]), np.sin(half[:, k : k + 1]) * axis], axis=1)
        q = qk if q is None else quat_mul(q, qk)
    return q, omega, domega


def _chain_rate_bound(b):
    """Upper bound of ‖Ω‖ for the x-y-z chain when ``|φ̇_i| <= b_i``.

    The chain's axes satisfy ``a1 ⊥ a2`` and ``a2 ⊥ a3`` at every attitude (only ``a1 · a3 =
    sin φ2`` can be non-zero), so ``‖Ω‖² <= (b1 + b3)² + b2²``: tighter than ``Σ b_i``.
    """
    return float(np.hypot(b[0] + b[2], b[1]))


def _sines(t, amp, freq_hz, phase):
    """``Σ_k amp_k sin(2π f_k t + p_k)`` per column and its first two derivatives.

    ``amp``, ``freq_hz``, ``phase`` have shape (3, K); returns three (N, 3) arrays.
    """
    w = 2.0 * np.pi * freq_hz  # (3, K)
    arg = t[:, None, None] * w[None] + phase[None]  # (N, 3, K)
    s, c = np.sin(arg), np.cos(arg)
    return (amp * s).sum(-1), (amp * w * c).sum(-1), (-amp * w**2 * s).sum(-1)


# ----------------------------------------------------------------------------------------------
# Trajectory generators
# ----------------------------------------------------------------------------------------------


def stationary(duration_s, rate_hz, *, frame="NED", seed: SeedLike = None, start_quat=None) -> Trajectory:
    """A sensor at rest at a (by default uniformly random) attitude.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length in s and sampling rate in Hz; ``floor(duration_s · rate_hz) + 1`` samples.
    frame : {"NED", "ENU"}
    seed : int, SeedSequence, Generator or None
        Draws the attitude.
    start_quat : array_like (4,), optional
        Attitude, sensor → ``frame``; uniformly random if omitted.

    Returns
    -------
    Trajectory
        Zero rate, zero linear acceleration, position at the origin.
    """
    frame = _check_frame(frame)
    t = time_axis(duration_s, rate_hz)
    q0 = _start_quat(start_quat, np.random.default_rng(seed), frame)
    n = t.shape[0]
    return _finish(t, np.tile(q0, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)), float(rate_hz), frame)


def random_rotation(
    duration_s,
    rate_hz,
    *,
    frame="NED",
    seed: SeedLike = None,
    max_rate_dps=100.0,
    n_sines=3,
    freq_hz=(0.05, 1.0),
    translation_m=0.0,
    translation_freq_hz=(0.1, 1.0),
    start_quat=None,
) -> Trajectory:
    """Random smooth 3-D rotation from a uniformly random start attitude.

    The attitude is ``q(t) = q0 ⊗ exp(φ1 x) ⊗ exp(φ2 y) ⊗ exp(φ3 z)`` where each angle rate
    ``φ̇_i`` is a sum of ``n_sines`` random sinusoids and ``φ_i(0) = 0``.  A composition of
    exponentials of analytic angles keeps the motion exact at every sampling rate, which a
    numerically integrated body rate would not.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length in s and sampling rate in Hz.
    frame : {"NED", "ENU"}
    seed : int, SeedSequence, Generator or None
        All random draws; the same seed gives the same motion at any ``rate_hz`` and frame.
    max_rate_dps : float
        Hard upper bound on the body rate ``‖ω‖`` in °/s (default 100).  Each angle rate is
        bounded by ``max_rate_dps / √5``, which bounds ``‖ω‖`` by ``max_rate_dps`` (see
        :func:`_chain_rate_bound`); typical peaks over a minute are 55–75 % of the bound.
    n_sines : int
        Sinusoids per angle (default 3).
    freq_hz : (float, float)
        Range of their frequencies in Hz.
    translation_m : float
        Amplitude (m) of an optional random sinusoidal translation per earth axis (default 0).
    translation_freq_hz : (float, float)
        Frequency range of that translation, Hz.
    start_quat : array_like (4,), optional
        Start attitude, sensor → ``frame``; uniformly random if omitted.

    Returns
    -------
    Trajectory
    """
    frame = _check_frame(frame)
    t = time_axis(duration_s, rate_hz)
    max_rate = np.deg2rad(non_negative("max_rate_dps", max_rate_dps))
    n_sines = _check_int("n_sines", n_sines, minimum=1)
    f_lo, f_hi = _check_range("freq_hz", freq_hz)
    if f_hi <= 0.0:
        raise ValueError(f"freq_hz must have a positive upper bound, got freq_hz={freq_hz!r}")
    trans = non_negative("translation_m", translation_m)
    tf_lo, tf_hi = _check_range("translation_freq_hz", translation_freq_hz)

    rng = np.random.default_rng(seed)
    q0 = _start_quat(start_quat, rng, frame)
    weights = rng.uniform(0.2, 1.0, (3, n_sines))
    per_axis = max_rate / _chain_rate_bound(np.ones(3))
    rate_amp = weights / weights.sum(axis=1, keepdims=True) * per_axis
    freqs = rng.uniform(f_lo, f_hi, (3, n_sines))
    freqs = np.maximum(freqs, 1e-6)  # a zero frequency would make the angle integral singular
    phases = rng.uniform(0.0, 2.0 * np.pi, (3, n_sines))
    t_amp = trans * rng.uniform(0.5, 1.0, (3, 2))
    t_freq = np.maximum(rng.uniform(tf_lo, tf_hi, (3, 2)), 1e-6)
    t_phase = rng.uniform(0.0, 2.0 * np.pi, (3, 2))

    # φ̇ = Σ a sin(wt+p)  ⇒  φ = Σ (a/w)(cos p − cos(wt+p)), so that φ(0) = 0.
    w = 2.0 * np.pi * freqs
    arg = t[:, None, None] * w[None] + phases[None]
    phi = (rate_amp / w * (np.cos(phases)[None] - np.cos(arg))).sum(-1)
    dphi = (rate_amp * np.sin(arg)).sum(-1)
    ddphi = (rate_amp * w * np.cos(arg)).sum(-1)
    q_chain, _, _ = rotation_chain(np.eye(3), phi, dphi, ddphi)
    q = quat_mul(q0, q_chain)

    # Translation: p = Σ A (sin(wt+p) − sin p), starting at the origin.
    p, _, acc = _sines(t, t_amp, t_freq, t_phase)
    p = p - (t_amp * np.sin(t_phase)).sum(-1)
    return _finish(t, q, acc, p, float(rate_hz), frame)


def swing(duration_s, rate_hz, *, frame="NED", seed: SeedLike = None, amplitude_deg=60.0, frequency_hz=1.2,
          arm_m=0.4, sway_deg=10.0, sway_hz=0.37) -> Trajectory:
    """A pendulum-like limb swing: a segment turning about a fixed horizontal pivot, the sensor on
    it ``arm_m`` below the pivot (a lower leg swinging from the knee, an arm from the shoulder).

    The swing angle is ``θ(t) = amplitude sin(2π f t) + sway sin(2π f_s t + 1)`` about a horizontal
    axis of random heading; the sensor's attitude is the segment's turned by a random mounting.
    Exact kinematics: the sensor at ``r = R(θ) (0, 0, arm)`` below the pivot (NED: +z down)
    accelerates by ``θ̈ a × r + θ̇² a × (a × r)`` (tangential and centripetal), no numerical
    differentiation. Peak rates: ``2π f amplitude`` (1.2 Hz, 60°: 7.9 rad/s, plus the sway).

    Parameters
    ----------
    duration_s, rate_hz : float
    frame : {"NED", "ENU"}
    seed : int, SeedSequence, Generator or None
        The pivot's heading and the mounting.
    amplitude_deg, frequency_hz : float
        The swing (deg, Hz).
    arm_m : float
        Distance (m) of the sensor from the pivot.
    sway_deg, sway_hz : float
        A slower second swing about the same axis (deg, Hz), so that no two periods are alike.

    Returns
    -------
    Trajectory
    """
    frame = _check_frame(frame)
    t = time_axis(duration_s, rate_hz)
    amp = np.deg2rad(non_negative("amplitude_deg", amplitude_deg))
    f = non_negative("frequency_hz", frequency_hz)
    arm = non_negative("arm_m", arm_m)
    sway = np.deg2rad(non_negative("sway_deg", sway_deg))
    fs = non_negative("sway_hz", sway_hz)
    rng = np.random.default_rng(seed)
    heading = rng.uniform(0.0, 2.0 * np.pi)
    axis = np.array([np.cos(heading), np.sin(heading), 0.0])
    mounting = _random_quat(rng)
    w, ws = 2.0 * np.pi * f, 2.0 * np.pi * fs
    th = amp * np.sin(w * t) + sway * np.sin(ws * t + 1.0)
    thd = amp * w * np.cos(w * t) + sway * ws * np.cos(ws * t + 1.0)
    thdd = -amp * w * w * np.sin(w * t) - sway * ws * ws * np.sin(ws * t + 1.0)
    segment = quat_from_rotvec(th[:, None] * axis)
    r = quat_rotate(segment, np.broadcast_to([0.0, 0.0, arm], (t.shape[0], 3)))
    a_r = np.cross(axis, r)
    acc = thdd[:, None] * a_r + thd[:, None] ** 2 * np.cross(axis, a_r)
    q = quat_mul(segment, np.broadcast_to(mounting, (t.shape[0], 4)))
    return _finish(t, q, acc, r, float(rate_hz), frame)


def _cycloid(tau, T):
    """Cycloidal motion profile on [0, T]: position, velocity, acceleration of a 0 → 1 move.

    ``s = τ/T − sin(2πτ/T)/(2π)``: zero velocity *and* zero acceleration at both ends (a robot
    controller's jerk-limited move), peak velocity ``2/T`` at mid-move.
    """
    x = 2.0 * np.pi * tau / T
    return tau / T - np.sin(x) / (2.0 * np.pi), (1.0 - np.cos(x)) / T, 2.0 * np.pi * np.sin(x) / T**2


def robot_path(
    duration_s,
    rate_hz,
    *,
    frame="NED",
    seed: SeedLike = None,
    max_speed_mps=1.0,
    max_rate_dps=20.0,
    max_angle_deg=90.0,
    max_acc_mps2=5.0,
    workspace_m=0.5,
    min_length_m=0.1,
    pause_s=(0.5, 2.0),
    start_quat=None,
) -> Trajectory:
    """Industrial-robot tool path like the paper's IRB 2400 test (Section III-A-1).

    A rest of ``pause_s`` duration, then a sequence of moves, each followed by a pause: the sensor
    moves on a straight line to a random point of a cube of half-side ``workspace_m`` around the
    start point, while it turns about a fixed random body axis.  Translation and rotation share a
    cycloidal profile (zero velocity and acceleration at both ends).  Each move's peak speed is
    drawn in [0.3, 1] · ``max_speed_mps`` (lowered where ``max_acc_mps2`` demands) and its peak
    rate in [0.3, 1] · ``max_rate_dps``; the paper's robot ran at up to 1 m/s and 20 °/s.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length in s and sampling rate in Hz.
    frame : {"NED", "ENU"}
    seed : int, SeedSequence, Generator or None
        All random draws; the same seed gives the same motion at any ``rate_hz`` and frame.
    max_speed_mps : float
        Upper bound of the linear speed, m/s (default 1.0).
    max_rate_dps : float
        Upper bound of the rotation rate, °/s (default 20); 0 gives pure translation.
    max_angle_deg : float
        Largest rotation of one move, ° (default 90); caps the rotation of long, slow moves.
    max_acc_mps2 : float
        Upper bound of the linear acceleration, m/s² (default 5, a brisk but ordinary industrial
        robot move); short moves are slowed down to respect it.
    workspace_m : float
        Half-side of the cube the targets are drawn in, m.
    min_length_m : float
        Shortest move, m (targets closer than this are drawn again).
    pause_s : (float, float)
        Range of the pause before every move, s.
    start_quat : array_like (4,), optional
        Start attitude, sensor → ``frame``; uniformly random if omitted.

    Returns
    -------
    Trajectory
        ``acc_lin`` is the analytic second derivative of ``pos``.
    """
    frame = _check_frame(frame)
    t = time_axis(duration_s, rate_hz)
    vmax = positive("max_speed_mps", max_speed_mps)
    wmax = np.deg2rad(non_negative("max_rate_dps", max_rate_dps))
    amax = np.deg2rad(non_negative("max_angle_deg", max_angle_deg))
    acc_max = positive("max_acc_mps2", max_acc_mps2)
    box = positive("workspace_m", workspace_m)
    lmin = positive("min_length_m", min_length_m)
    if lmin >= box:
        raise ValueError(f"min_length_m must be smaller than workspace_m={box!r}, got min_length_m={min_length_m!r}")
    p_lo, p_hi = _check_range("pause_s", pause_s)
    rng = np.random.default_rng(seed)
    q = _start_quat(start_quat, rng, frame)

    # Build the move list up to the duration; it depends on the seed only, never on rate_hz.
    starts, lengths, q_start, p_start, disp, axis, angle = [], [], [], [], [], [], []
    pos = np.zeros(3)
    t_now = rng.uniform(p_lo, p_hi)
    end = float(t[-1])
    while t_now <= end:
        while True:
            target = rng.uniform(-box, box, 3)
            d = target - pos
            if np.linalg.norm(d) >= lmin:
                break
        speed = vmax * rng.uniform(0.3, 1.0)
        length = np.linalg.norm(d)
        # Cycloid: peak speed 2 L / T, peak acceleration 2π L / T²; the slower limit wins.
        T = max(2.0 * length / speed, np.sqrt(2.0 * np.pi * length / acc_max))
        u = _random_unit(rng)
        theta = min(0.5 * T * wmax * rng.uniform(0.3, 1.0), amax)  # peak rate is 2 Θ / T
        starts.append(t_now), lengths.append(T), q_start.append(q), p_start.append(pos)
        disp.append(d), axis.append(u), angle.append(theta)
        q = quat_normalize(quat_mul(q, quat_from_rotvec(theta * u)))
        pos = target
        t_now += T + rng.uniform(p_lo, p_hi)

    n = t.shape[0]
    q_out = np.tile(q, (n, 1)) if not starts else np.tile(q_start[0], (n, 1))
    p_out = np.zeros((n, 3))
    a_out = np.zeros((n, 3))
    if starts:
        starts_a = np.asarray(starts)
        idx = np.searchsorted(starts_a, t, side="right") - 1
        moving_or_after = idx >= 0
        k = idx[moving_or_after]
        T = np.asarray(lengths)[k]
        tau = np.clip(t[moving_or_after] - starts_a[k], 0.0, T)
        s, _, sdd = _cycloid(tau, T)
        sdd = np.where(tau < T, sdd, 0.0)  # exactly at rest during the pause after the move
        rotv = (np.asarray(angle)[k] * s)[:, None] * np.asarray(axis)[k]
        q_out[moving_or_after] = quat_mul(np.asarray(q_start)[k], quat_from_rotvec(rotv))
        p_out[moving_or_after] = np.asarray(p_start)[k] + s[:, None] * np.asarray(disp)[k]
        a_out[moving_or_after] = sdd[:, None] * np.asarray(disp)[k]
    return _finish(t, q_out, a_out, p_out, float(rate_hz), frame)


def human_segment(
    duration_s,
    rate_hz,
    *,
    frame="NED",
    seed: SeedLike = None,
    amplitude_deg=(20.0, 60.0),
    freq_hz=(0.3, 2.0),
    n_osc=2,
    main_axis=None,
    minor_axis_scale=0.3,
    max_rate_dps=300.0,
    segment_length_m=None,
    start_quat=None,
) -> Trajectory:
    """Oscillations of a human body segment about a joint (knee extension, ankle, shoulder…).

    Like the paper's exercises (Section III-A-3: foot, lower leg, upper arm, head), the segment
    oscillates mainly about one body axis, with smaller oscillations about the other two, around
    a random base attitude: ``q(t) = q_base ⊗ exp(φ1 x) ⊗ exp(φ2 y) ⊗ exp(φ3 z)``, each ``φ_i`` a
    sum of ``n_osc`` sinusoids.  The main axis' total amplitude is drawn in ``amplitude_deg``, the
    minor axes' in ``minor_axis_scale · amplitude_deg``; frequencies are drawn in ``freq_hz``.

    The joint is fixed at the earth origin and the sensor sits on the segment's long axis (body
    +z) at ``segment_length_m`` from it, so the linear acceleration is that of a point on a
    rotating lever, ``a = R (ω̇ × r + ω × (ω × r))``, computed exactly.

    Parameters
    ----------
    duration_s, rate_hz : float
        Length in s and sampling rate in Hz.
    frame : {"NED", "ENU"}
    seed : int, SeedSequence, Generator or None
        All random draws; the same seed gives the same motion at any ``rate_hz`` and frame.
    amplitude_deg : (float, float)
        Range of the main axis' total oscillation amplitude, ° (default 20–60).
    freq_hz : (float, float)
        Range of the oscillation frequencies, Hz (default 0.3–2).
    n_osc : int
        Sinusoids per axis (default 2).
    main_axis : {0, 1, 2}, optional
        Body axis of the main oscillation (2 = the segment's long axis); random if omitted.
    minor_axis_scale : float
        Amplitude of the two minor axes relative to the main one (default 0.3).
    max_rate_dps : float or None
        Hard bound on ‖ω‖ in °/s (default 300, the MTi's default gyro full scale).  It is shared
        60:20:20 between the main and the minor axes' angle rates; where a large amplitude would exceed an
        axis' share, the frequency range is lowered (large swings are slow, as in real limbs) and,
        only if even ``freq_hz[0]`` is too fast, the amplitude.  None: no bound.  Typical peaks
        are 35–80 % of the bound.
    segment_length_m : float, optional
        Joint-to-sensor distance, m; drawn in [0.3, 0.4] if omitted.
    start_quat : array_like (4,), optional
        Base attitude, sensor → ``frame``; uniformly random if omitted.

    Returns
    -------
    Trajectory
    """
    frame = _check_frame(frame)
    t = time_axis(duration_s, rate_hz)
    a_lo, a_hi = _check_range("amplitude_deg", amplitude_deg)
    f_lo, f_hi = _check_range("freq_hz", freq_hz)
    if f_lo <= 0.0:
        raise ValueError(f"freq_hz must be positive, got freq_hz={freq_hz!r}")
    n_osc = _check_int("n_osc", n_osc, minimum=1)
    if main_axis is not None and main_axis not in (0, 1, 2):
        raise ValueError(f"main_axis must be 0, 1, 2 or None, got main_axis={main_axis!r}")
    minor = non_negative("minor_axis_scale", minor_axis_scale)
    cap = None if max_rate_dps is None else np.deg2rad(positive("max_rate_dps", max_rate_dps))
    if segment_length_m is not None:
        segment_length_m = positive("segment_length_m", segment_length_m)

    rng = np.random.default_rng(seed)
    q_base = _start_quat(start_quat, rng, frame)
    # Always draw, so that giving main_axis or segment_length_m does not reshuffle the rest.
    axis_draw = int(rng.integers(3))
    length_draw = rng.uniform(0.3, 0.4)
    main = axis_draw if main_axis is None else int(main_axis)
    length = length_draw if segment_length_m is None else segment_length_m

    scale = np.full(3, minor)
    scale[main] = 1.0
    share = np.full(3, 0.2)
    share[main] = 0.6
    share = share / _chain_rate_bound(share)
    amp_total = np.deg2rad(rng.uniform(a_lo, a_hi, 3)) * scale
    weights = rng.uniform(0.3, 1.0, (3, n_osc))
    u_freq = rng.uniform(0.0, 1.0, (3, n_osc))
    phases = rng.uniform(0.0, 2.0 * np.pi, (3, n_osc))

    f_top = np.full(3, f_hi)
    if cap is not None:
        budget = cap * share
        # Σ_k 2π f_k A_k ≤ 2π f_top Σ_k A_k ≤ budget keeps each angle rate within its share.
        f_top = np.minimum(f_hi, budget / (2.0 * np.pi * np.maximum(amp_total, 1e-300)))
        too_fast = f_top < f_lo
        amp_total = np.where(too_fast, budget / (2.0 * np.pi * f_lo), amp_total)
        f_top = np.maximum(f_top, f_lo)
    amp = weights / weights.sum(axis=1, keepdims=True) * amp_total[:, None]
    freqs = f_lo + u_freq * (f_top - f_lo)[:, None]

    phi, dphi, ddphi = _sines(t, amp, freqs, phases)
    q_chain, omega, domega = rotation_chain(np.eye(3), phi, dphi, ddphi)
    q = quat_mul(q_base, q_chain)
    # Lever arm in the chain's base frame, then into NED with the (constant) base attitude.
    r = quat_rotate(q_chain, np.array([0.0, 0.0, length]))
    acc_base = np.cross(domega, r) + np.cross(omega, np.cross(omega, r))
    pos = quat_rotate(q_base, r)
    acc = quat_rotate(q_base, acc_base)
    return _finish(t, q, acc, pos, float(rate_hz), frame)


# ----------------------------------------------------------------------------------------------
# Sensor model and measurement simulation
# ----------------------------------------------------------------------------------------------

_DEG = np.pi / 180.0


def _bias_field(value, name):
    """A bias given as a magnitude (random direction) or an explicit 3-vector."""
    arr = np.asarray(value, dtype=float)
    if arr.shape == ():
        if not np.isfinite(arr) or arr < 0.0:
            raise ValueError(f"{name} must be a magnitude >= 0 or a 3-vector, got {name}={value!r}")
        return float(arr)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a magnitude >= 0 or a 3-vector, got {name}={value!r}")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class SensorModel:
    """Error model of a MARG unit; the defaults are an Xsens MTi / MTi-G (2008–2012 generation).

    The paper used an MTi and an MTi-G, both at 100 Hz.  White-noise fields are one-sided noise
    densities; a sample at ``rate_hz`` gets a standard deviation ``density · √rate_hz``.

    Sources: Xsens, *MTi and MTx User Manual and Technical Documentation* (MT0100P) and *MTi-G
    User Manual* (MT0137P), sensor specification tables: rate of turn ±300 °/s full scale, noise
    0.05 °/s/√Hz, bias stability 1 °/s (1σ); acceleration ±50 m/s² full scale, noise
    0.002 m/s²/√Hz, bias stability 0.02 m/s²; magnetic field ±750 mGauss, noise 0.5 mGauss (1σ).
    The MT0100P amendment table (noise 0.04 °/s/√Hz for the ±150 °/s option, 0.004 m/s²/√Hz for
    the ±180 m/s² option, "see table 1" for the ±300 °/s and ±50 m/s² defaults) and the MTi-G
    column of Table 6 in Mathematical Problems in Engineering 2013, article 435286 (gyro bias
    3600 °/h, noise 3 °/√h = 0.05 °/s/√Hz; accelerometer bias 2000 µg, noise 0.12 m/s/√h =
    0.002 m/s²/√Hz) corroborate these values.  The magnetometer figure and the table-1 values
    themselves are quoted from the manuals and have not been re-read from a copy.

    Attributes
    ----------
    gyr_noise_rps_per_sqrthz : float
        Gyroscope white-noise density, rad/s/√Hz.  MTi: 0.05 °/s/√Hz (≈ 8.7e-4), i.e. 0.5 °/s per
        sample at 100 Hz.
    gyr_bias_rps : float or (3,) tuple
        Constant (turn-on) gyroscope bias, rad/s: a magnitude with a uniformly random direction,
        or an explicit body-frame vector.  MTi: bias stability 1 °/s (1σ), used as the magnitude.
    gyr_bias_rw_rps_per_sqrts : float
        Bias random-walk density (drifting bias), rad/s/√s; the bias moves by
        ``density · √Δt`` per sample.  Not on the MTi datasheet: 1e-4 rad/s/√s (≈ 0.06 °/s of drift
        in 100 s, a few percent of the turn-on bias) is an assumed, typical MEMS figure.
    acc_noise_mps2_per_sqrthz : float
        Accelerometer white-noise density, m/s²/√Hz.  MTi: 0.002, i.e. 0.02 m/s² at 100 Hz.
    acc_bias_mps2 : float or (3,) tuple
        Constant accelerometer bias, m/s² (magnitude with random direction, or a vector).  Default
        0 because the paper's observer has no accelerometer-bias state; the MTi's bias stability,
        0.02 m/s², is the realistic setting.
    mag_noise_rel : float
        Magnetometer white noise, standard deviation per sample *relative to the field norm*
        (absolute σ = ``mag_noise_rel · field_norm``).  MTi: 0.5 mGauss in a 500 mGauss field,
        1e-3.  The datasheet gives an RMS value at the sensor's 10 Hz bandwidth, not a density, so
        it does not scale with the sampling rate.
    gyr_range_rps, acc_range_mps2 : float or None
        Full scale; outputs are clipped to ±range when set.  Default None (no clipping); MTi:
        300 °/s and 50 m/s².
    """

    gyr_noise_rps_per_sqrthz: float = 0.05 * _DEG
    gyr_bias_rps: Union[float, tuple] = 1.0 * _DEG
    gyr_bias_rw_rps_per_sqrts: float = 1e-4
    acc_noise_mps2_per_sqrthz: float = 0.002
    acc_bias_mps2: Union[float, tuple] = 0.0
    mag_noise_rel: float = 1e-3
    gyr_range_rps: Optional[float] = None
    acc_range_mps2: Optional[float] = None

    def __post_init__(self):
        for name in ("gyr_noise_rps_per_sqrthz", "gyr_bias_rw_rps_per_sqrts", "acc_noise_mps2_per_sqrthz", "mag_noise_rel"):
            object.__setattr__(self, name, non_negative(name, getattr(self, name)))
        for name in ("gyr_bias_rps", "acc_bias_mps2"):
            object.__setattr__(self, name, _bias_field(getattr(self, name), name))
        for name in ("gyr_range_rps", "acc_range_mps2"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, positive(name, v))

    @classmethod
    def ideal(cls) -> "SensorModel":
        """A perfect sensor: no noise, no bias, no clipping."""
        return cls(gyr_noise_rps_per_sqrthz=0.0, gyr_bias_rps=0.0, gyr_bias_rw_rps_per_sqrts=0.0,
                   acc_noise_mps2_per_sqrthz=0.0, acc_bias_mps2=0.0, mag_noise_rel=0.0)

    def gyr_noise_std_rps(self, rate_hz: float) -> float:
        """Per-sample gyroscope white-noise standard deviation at ``rate_hz``, rad/s."""
        return self.gyr_noise_rps_per_sqrthz * np.sqrt(positive("rate_hz", rate_hz))

    def acc_noise_std_mps2(self, rate_hz: float) -> float:
        """Per-sample accelerometer white-noise standard deviation at ``rate_hz``, m/s²."""
        return self.acc_noise_mps2_per_sqrthz * np.sqrt(positive("rate_hz", rate_hz))


@dataclass
class Marg:
    """A simulated MARG recording with its ground truth.

    Attributes
    ----------
    gyr : ndarray (N, 3)
        Measured angular rate, rad/s, body frame (truth + bias + noise).
    acc : ndarray (N, 3)
        Measured specific force, m/s², body frame.
    mag : ndarray (N, 3)
        Measured magnetic field, body frame, in the unit of ``field_norm``.
    gyr_bias : ndarray (N, 3)
        True gyroscope bias in each sample, rad/s.
    acc_bias : ndarray (N, 3)
        True accelerometer bias, m/s².
    t_s : ndarray (N,)
        Sample times, s.
    rate_hz : float
    frame : {"NED", "ENU"}
    quat : ndarray (N, 4)
        True attitude, sensor → earth.
    traj : Trajectory
        The motion the recording was made from.
    mag_ref : ndarray (3,)
        Earth-frame magnetic field used (eq. 16 with ``field_norm`` and ``inclination_deg``).
    gravity_ref : ndarray (3,)
        Earth-frame gravitational acceleration ``g_N`` used, m/s².
    field_norm : float
    inclination_deg : float
    """

    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    gyr_bias: np.ndarray
    acc_bias: np.ndarray
    t_s: np.ndarray
    rate_hz: float
    frame: str
    quat: np.ndarray
    traj: Trajectory
    mag_ref: np.ndarray
    gravity_ref: np.ndarray
    field_norm: float
    inclination_deg: float

    def __len__(self) -> int:
        return self.t_s.shape[0]


def _bias_vector(value, rng) -> np.ndarray:
    direction = _random_unit(rng)  # drawn always, so the noise streams do not depend on the form
    if isinstance(value, tuple):
        return np.asarray(value, dtype=float)
    return value * direction


def simulate(
    traj: Trajectory,
    *,
    sensor: Optional[SensorModel] = SensorModel(),
    field_norm=0.5,
    inclination_deg=60.0,
    gravity_mps2=9.81,
    seed: SeedLike = None,
) -> Marg:
    """Sensor signals of a trajectory.

    ``gyr = traj.gyr + bias + noise``; ``acc = R(q)ᵀ (a_lin − g_N) + acc_bias + noise``;
    ``mag = R(q)ᵀ m + noise``, with ``g_N`` from :func:`gravity_vector` and ``m`` from
    :func:`magnetic_field_vector` for ``traj.frame``.  The gyroscope bias starts at
    ``sensor.gyr_bias_rps`` and random-walks from there.

    Parameters
    ----------
    traj : Trajectory
    sensor : SensorModel or None
        Error model (default: MTi).  None or :meth:`SensorModel.ideal` gives noise-free signals.
    field_norm : float
        Magnetic field norm in the magnetometer's unit (default 0.5 Gauss, paper eq. 16).
    inclination_deg : float
        Magnetic dip angle, ° (default 60, the paper's value); positive below the horizontal.
    gravity_mps2 : float
        Gravitational acceleration, m/s².
    seed : int, SeedSequence, Generator or None
        Draws bias directions and noise.  The draws do not depend on ``traj.frame``, so the NED
        and ENU versions of one motion give identical signals.

    Returns
    -------
    Marg
    """
    if not isinstance(traj, Trajectory):
        raise ValueError(f"traj must be a Trajectory, got traj={type(traj).__name__}")
    if sensor is None:
        sensor = SensorModel.ideal()
    if not isinstance(sensor, SensorModel):
        raise ValueError(f"sensor must be a SensorModel or None, got sensor={type(sensor).__name__}")
    g_n = gravity_vector(traj.frame, gravity_mps2)
    m_n = magnetic_field_vector(traj.frame, field_norm, inclination_deg)
    rng = np.random.default_rng(seed)
    n = len(traj)
    rate = traj.rate_hz

    # Fixed draw order and shapes whatever the settings, so one seed gives the same noise
    # realisation for e.g. different bias values.
    b_gyr0 = _bias_vector(sensor.gyr_bias_rps, rng)
    b_acc = _bias_vector(sensor.acc_bias_mps2, rng)
    walk = rng.standard_normal((n, 3))
    n_gyr = rng.standard_normal((n, 3))
    n_acc = rng.standard_normal((n, 3))
    n_mag = rng.standard_normal((n, 3))

    walk[0] = 0.0  # the first sample carries exactly the turn-on bias
    gyr_bias = b_gyr0 + np.cumsum(walk, axis=0) * (sensor.gyr_bias_rw_rps_per_sqrts * np.sqrt(1.0 / rate))
    acc_bias = np.tile(b_acc, (n, 1))

    q_inv = quat_conj(traj.quat)
    gyr = traj.gyr + gyr_bias + n_gyr * sensor.gyr_noise_std_rps(rate)
    acc = quat_rotate(q_inv, traj.acc_lin - g_n) + acc_bias + n_acc * sensor.acc_noise_std_mps2(rate)
    mag = quat_rotate(q_inv, np.broadcast_to(m_n, (n, 3))) + n_mag * (sensor.mag_noise_rel * float(field_norm))
    if sensor.gyr_range_rps is not None:
        gyr = np.clip(gyr, -sensor.gyr_range_rps, sensor.gyr_range_rps)
    if sensor.acc_range_mps2 is not None:
        acc = np.clip(acc, -sensor.acc_range_mps2, sensor.acc_range_mps2)

    return Marg(gyr=gyr, acc=acc, mag=mag, gyr_bias=gyr_bias, acc_bias=acc_bias, t_s=traj.t_s.copy(),
                rate_hz=rate, frame=traj.frame, quat=traj.quat.copy(), traj=traj, mag_ref=m_n,
                gravity_ref=g_n, field_norm=float(field_norm), inclination_deg=float(inclination_deg))


_GENERATORS = {
    "robot": robot_path,
    "human": human_segment,
    "random": random_rotation,
    "static": stationary,
}
_SIM_KEYS = ("sensor", "field_norm", "inclination_deg", "gravity_mps2")


def make_recording(kind="robot", duration_s=60.0, rate_hz=100.0, frame="NED", seed: SeedLike = None, **kw) -> Marg:
    """Generate a trajectory and simulate its sensor signals in one call.

    Parameters
    ----------
    kind : {"robot", "human", "random", "static"}
        :func:`robot_path`, :func:`human_segment`, :func:`random_rotation` or :func:`stationary`.
    duration_s, rate_hz : float
        Length in s (default 60) and sampling rate in Hz (default 100, the paper's MTi rate).
    frame : {"NED", "ENU"}
    seed : int, SeedSequence or None
        Split into independent seeds for the motion and for the sensor errors.
    **kw
        ``sensor``, ``field_norm``, ``inclination_deg`` and ``gravity_mps2`` go to
        :func:`simulate`; everything else to the trajectory generator.

    Returns
    -------
    Marg
    """
    if kind not in _GENERATORS:
        raise ValueError(f"kind must be one of {sorted(_GENERATORS)}, got kind={kind!r}")
    if isinstance(seed, np.random.Generator):
        raise ValueError("seed must be an int, a SeedSequence or None for make_recording, got a Generator")
    sim_kw = {k: kw.pop(k) for k in _SIM_KEYS if k in kw}
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    seed_traj, seed_sim = ss.spawn(2)
    traj = _GENERATORS[kind](duration_s, rate_hz, frame=frame, seed=seed_traj, **kw)
    return simulate(traj, seed=seed_sim, **sim_kw)


# ----------------------------------------------------------------------------------------------
# Scenario building blocks: rest periods, linear-acceleration segments, magnetic disturbances
# ----------------------------------------------------------------------------------------------


def _window(t_s, start_s, duration_s) -> np.ndarray:
    """Samples with ``start_s <= t < start_s + duration_s`` (bool mask)."""
    start_s = non_negative("start_s", start_s)
    duration_s = positive("duration_s", duration_s)
    return (t_s >= start_s - 1e-9) & (t_s < start_s + duration_s - 1e-9)


def with_rest(traj: Trajectory, before_s=0.0, after_s=0.0) -> Trajectory:
    """The same motion with the sensor held still before and/or after it.

    The first attitude and position are held for ``before_s`` and the last ones for ``after_s``
    (rounded to whole samples); the motion itself is shifted by the rest before it.  The rate and
    the linear acceleration are exactly zero at rest, and the motion's own samples keep their
    values, except that its first sample, reached from the held attitude, gets zero rate; so the
    zero-order-hold gyro ↔ quaternion identity of :class:`Trajectory` still holds.  A motion that
    starts or ends with a non-zero rate or acceleration gets a step there.

    Parameters
    ----------
    traj : Trajectory
    before_s, after_s : float
        Rest before and after the motion, s (>= 0).

    Returns
    -------
    Trajectory
        ``len(traj) + round(before_s · rate) + round(after_s · rate)`` samples.
    """
    if not isinstance(traj, Trajectory):
        raise ValueError(f"traj must be a Trajectory, got traj={type(traj).__name__}")
    n0 = int(round(non_negative("before_s", before_s) * traj.rate_hz))
    n1 = int(round(non_negative("after_s", after_s) * traj.rate_hz))
    q = np.concatenate([np.tile(traj.quat[0], (n0, 1)), traj.quat, np.tile(traj.quat[-1], (n1, 1))])
    pos = np.concatenate([np.tile(traj.pos[0], (n0, 1)), traj.pos, np.tile(traj.pos[-1], (n1, 1))])
    acc = np.concatenate([np.zeros((n0, 3)), traj.acc_lin, np.zeros((n1, 3))])
    gyr = np.concatenate([np.zeros((n0, 3)), traj.gyr, np.zeros((n1, 3))])
    if n0 > 0:
        gyr[n0] = 0.0  # the motion's first sample is reached from the held attitude: no rotation
    t = np.arange(q.shape[0]) / traj.rate_hz
    return Trajectory(t_s=t, quat=q, gyr=gyr, acc_lin=acc, pos=pos, rate_hz=traj.rate_hz, frame=traj.frame)


def add_linear_acceleration(traj: Trajectory, acc_mps2, start_s, duration_s) -> Trajectory:
    """The same motion with a constant linear acceleration added during a time window.

    For ``start_s <= t < start_s + duration_s`` the sensor accelerates by ``acc_mps2`` (earth
    frame of ``traj``, m/s²) on top of its own motion, and keeps the velocity gained afterwards
    (a vehicle that speeds up and then cruises, a lift).  ``pos`` gets the exact double integral
    (``½ a τ²`` in the window, ``½ a T² + a T (t − t_end)`` after), so ``acc_lin`` stays its second
    derivative except at the window's edges.  The attitude and rate are unchanged.

    Two calls with opposite accelerations back to back give a push with no net velocity; a short
    one of tens of m/s² over 10–30 ms is a tap or an impact.

    Parameters
    ----------
    traj : Trajectory
    acc_mps2 : array_like (3,)
        Added acceleration in the earth frame (``traj.frame``), m/s².
    start_s, duration_s : float
        Window, s.

    Returns
    -------
    Trajectory
    """
    if not isinstance(traj, Trajectory):
        raise ValueError(f"traj must be a Trajectory, got traj={type(traj).__name__}")
    a = np.asarray(acc_mps2, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"acc_mps2 must be a finite 3-vector, got acc_mps2={acc_mps2!r}")
    inside = _window(traj.t_s, start_s, duration_s)
    t0 = float(start_s)
    t_end = t0 + float(duration_s)
    tau = np.clip(traj.t_s - t0, 0.0, float(duration_s))
    after = np.maximum(traj.t_s - t_end, 0.0)
    dpos = (0.5 * tau**2 + float(duration_s) * after)[:, None] * a
    return replace(traj, acc_lin=traj.acc_lin + inside[:, None] * a, pos=traj.pos + dpos,
                   quat=traj.quat.copy(), gyr=traj.gyr.copy())


def add_mag_disturbance(rec: Marg, field, start_s, duration_s, *, axes="sensor", ramp_s=0.0) -> Marg:
    """A recording whose magnetometer sees an extra field during a time window.

    ``axes="sensor"``: the field is fixed in sensor axes and moves with the sensor (a magnet, a
    speaker or a phone strapped next to it: a temporary hard-iron offset).  ``axes="earth"``: the
    field is fixed in the earth frame (``rec.frame``) and is rotated into sensor axes with the true
    attitude (a steel structure or a magnet fixed near the path).  Everything else, the truth
    included, is unchanged.

    Parameters
    ----------
    rec : Marg
    field : array_like (3,)
        The added field in the magnetometer's unit (compare ``rec.field_norm``).
    start_s, duration_s : float
        Window, s.
    axes : {"sensor", "earth"}
    ramp_s : float
        Linear fade in at the start and fade out at the end, s (0: a step), each inside the
        window; at most half of ``duration_s``.

    Returns
    -------
    Marg
        A new recording with a new ``mag``; its other arrays are those of ``rec`` (shared).
    """
    if not isinstance(rec, Marg):
        raise ValueError(f"rec must be a Marg, got rec={type(rec).__name__}")
    f = np.asarray(field, dtype=float)
    if f.shape != (3,) or not np.all(np.isfinite(f)):
        raise ValueError(f"field must be a finite 3-vector, got field={field!r}")
    if axes not in ("sensor", "earth"):
        raise ValueError(f"axes must be 'sensor' or 'earth', got axes={axes!r}")
    inside = _window(rec.t_s, start_s, duration_s)
    ramp = non_negative("ramp_s", ramp_s)
    if ramp > 0.5 * float(duration_s):
        raise ValueError(f"ramp_s must be at most duration_s / 2, got ramp_s={ramp_s!r}")
    w = inside.astype(float)
    if ramp > 0.0:
        tau = rec.t_s - float(start_s)
        w *= np.clip(np.minimum(tau, float(duration_s) - tau) / ramp, 0.0, 1.0)
    if axes == "sensor":
        extra = w[:, None] * f
    else:
        extra = w[:, None] * quat_rotate(quat_conj(rec.quat), np.broadcast_to(f, (len(rec), 3)))
    return replace(rec, mag=rec.mag + extra)
