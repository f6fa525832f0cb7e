"""Simulated sessions of a chain of body segments with one MARG sensor on each, and exact truth.

:func:`simulate_chain` moves the segments of a :class:`coahrs.body.model.BodyModel` (any tree: a
knee of two segments, an arm, a leg of three, a pendulum of five) with one of the movements of
:mod:`coahrs.body.movements`, mounts each sensor at a rotation (random unless given) and a lever arm
on its segment, and makes its signals with the single-sensor machinery of :mod:`coahrs.sim`
(:func:`coahrs.sim.simulate`: MEMS noise, a gyroscope bias per sensor, the magnetic field;
:func:`coahrs.sim.add_mag_disturbance` for a field that only one sensor sees).

Kinematics, exact and analytic (no numerical differentiation): each joint's relative orientation
is the product of rotations about its convention's axes (:meth:`Convention.factors`) by angles
with known first and second derivatives (:func:`coahrs.sim.rotation_chain`), so that for a child
segment c of parent p through a joint at ``r_j`` (fixed in p's axes)

- ``q_c = q_p ⊗ q_rel``, ``ω_c = ω_p + R_p Ω_rel``, ``ω̇_c = ω̇_p + R_p Ω̇_rel + ω_p × R_p Ω_rel``;
- the child's origin (the joint) ``o_c = o_p + R_p r_j`` accelerates by
  ``a_c = a_p + ω̇_p × r + ω_p × (ω_p × r)`` with ``r = R_p r_j``;
- a sensor at ``r_s`` on segment s (in s's axes) accelerates by ``a_s + ω̇_s × r + ω_s × (ω_s × r)``
  with ``r = R_s r_s``: the tangential and centripetal terms of its lever arm, on top of which
  :func:`coahrs.sim.simulate` adds gravity (specific force).

Segments follow the ISB axes (X anterior, Y superior along the segment, Z to the right); a segment
hangs from its origin along −Y, and a child's joint is at ``(0, −length, 0)`` of its parent. The
body faces a random heading, upright at zero angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional, Tuple

import numpy as np

from ..quaternion import quat_from_matrix, quat_mul, quat_rotate
from ..sim import (
    Marg,
    SensorModel,
    Trajectory,
    add_mag_disturbance,
    rotation_chain,
    simulate,
    time_axis,
    trajectory_from_attitude,
)
from .model import BodyModel
from . import movements
from .movements import Profile

__all__ = ["MagDisturbance", "ChainRecording", "simulate_chain"]

_EYE = np.eye(3)


@dataclass(frozen=True)
class MagDisturbance:
    """An extra magnetic field at one sensor only (see :func:`coahrs.sim.add_mag_disturbance`).

    Attributes
    ----------
    sensor : str
        The sensor's name in the model.
    field : (3,) tuple
        The added field, in the magnetometer's unit (compare ``field_norm``).
    start_s, duration_s : float
    axes : {"earth", "sensor"}
        Fixed in the earth frame (a steel structure near the sensor's path) or moving with the
        sensor (a magnet strapped next to it).
    ramp_s : float
    """

    sensor: str
    field: Tuple[float, float, float]
    start_s: float
    duration_s: float
    axes: str = "earth"
    ramp_s: float = 0.0


@dataclass
class ChainRecording:
    """A simulated session of a chain and its truth.

    Attributes
    ----------
    model : BodyModel
    movement : str
    t_s : ndarray (N,)
    rate_hz : float
    frame : {"NED", "ENU"}
    segments : dict of str → Trajectory
        Each segment's true motion (segment → earth attitude, its body rates under the zero-order
        hold, the position and linear acceleration of its origin).
    joint_quat : dict of str → ndarray (N, 4)
        Each joint's true ``conj(q_parent) ⊗ q_child`` of the two segments.
    joint_angles_deg : dict of str → ndarray (N, dof)
        Each joint's true angles in its convention.
    mounting : dict of str → ndarray (4,)
        Each sensor's sensor → segment rotation: ``q_sensor = q_segment ⊗ mounting``.
    sensor_offset_m : dict of str → ndarray (3,)
        Each sensor's position on its segment, in the segment's axes, from the segment's origin, m.
    sensors : dict of str → Marg
        Each sensor's recording (its ``quat`` the sensor's true attitude, its ``gyr_bias`` the bias).
    """

    model: BodyModel
    movement: str
    t_s: np.ndarray
    rate_hz: float
    frame: str
    segments: Dict[str, Trajectory]
    joint_quat: Dict[str, np.ndarray]
    joint_angles_deg: Dict[str, np.ndarray]
    mounting: Dict[str, np.ndarray]
    sensor_offset_m: Dict[str, np.ndarray]
    sensors: Dict[str, Marg]

    def __len__(self) -> int:
        return self.t_s.shape[0]

    def inputs(self, sensor: str):
        """``(gyr, acc, mag)`` of ``sensor``, the tuple form of ``coahrs.relative_orientation``."""
        if sensor not in self.sensors:
            raise ValueError(f"no sensor {sensor!r} in the session (sensors: {', '.join(self.sensors)})")
        m = self.sensors[sensor]
        return m.gyr, m.acc, m.mag


def _per_name(name, value, names, width, default):
    """``{n: value for n in names}`` from a single value or a dict (missing keys → default(n))."""
    out = {}
    given = value if isinstance(value, dict) else {}
    unknown = set(given) - set(names)
    if unknown:
        raise ValueError(f"{name} names {', '.join(map(repr, sorted(unknown)))}, not in the model "
                         f"({', '.join(names)})")
    for n in names:
        v = given.get(n, default(n)) if isinstance(value, dict) or value is None else value
        arr = np.asarray(v, dtype=float)
        if arr.shape != width or not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} for {n!r} must be finite, shape {width}, got {v!r}")
        out[n] = arr
    return out


def _random_quat(rng):
    q = rng.standard_normal(4)
    return q / np.linalg.norm(q)


def _mountings(model, mounting, rng):
    draws = {s.sensor: _random_quat(rng) for s in model.segments}  # drawn always: seeds stay aligned
    if isinstance(mounting, dict):
        out = _per_name("mounting", mounting, model.sensors, (4,), lambda n: draws[n])
    elif mounting in ("random", "model"):
        fallback = draws if mounting == "random" else {n: np.array([1.0, 0, 0, 0]) for n in draws}
        out = {s.sensor: np.asarray(s.mounting if s.mounting is not None else fallback[s.sensor], dtype=float)
               for s in model.segments}
    else:
        raise ValueError(f"mounting must be 'random', 'model' or a dict of sensor → [w, x, y, z], got mounting={mounting!r}")
    for n, q in out.items():
        if np.linalg.norm(q) < 1e-9:
            raise ValueError(f"mounting for {n!r} must be a non-zero quaternion, got {q.tolist()!r}")
        out[n] = q / np.linalg.norm(q)
    return out


def _evaluate(profiles, t):
    vals = [p.evaluate(t) for p in profiles]
    return tuple(np.stack([v[k] for v in vals], axis=1) for k in range(3))


def _joint_profiles(conv, profiles: Tuple[Profile, ...]):
    """The movement's profiles in the joint convention's terms: the first (a flexion, about +Z) with
    the sign of the convention's first axis, and a proper Euler sequence's middle angle kept 60° off
    its gimbal lock (an arm hanging straight down is exactly there)."""
    axes, signs = conv.factors()
    z = signs[0] * axes[0][2]
    first = profiles[0]
    if z < -0.5:
        first = Profile(-first.offset_deg, tuple((-a, f, p) for a, f, p in first.sines),
                        tuple((-h, f, c, k) for h, f, c, k in first.bumps))
    out = (first,) + tuple(profiles[1:])
    if conv.dof == 3 and np.allclose(axes[0], axes[2]):
        mid = out[1]
        out = (out[0], Profile(mid.offset_deg + 60.0, mid.sines, mid.bumps), out[2])
    return out


def simulate_chain(model: BodyModel, duration_s=60.0, rate_hz=100.0, *, movement="pendulum", frame="ENU",
                   seed=None, sensor: Optional[SensorModel] = SensorModel(), segment_length_m=0.4,
                   mounting="random", sensor_offset_m=None, mag_disturbance: Optional[MagDisturbance] = None,
                   field_norm=0.5, inclination_deg=60.0, gravity_mps2=9.81) -> ChainRecording:
    """A simulated session of ``model``'s chain: every segment's and joint's truth, every sensor's
    signals.

    Parameters
    ----------
    model : BodyModel
        The chain: segments, their sensors, the joints with their types and conventions.
    duration_s, rate_hz : float
        Length (s) and sampling rate (Hz).
    movement : {"gait", "reach", "pendulum", "varied"}
        See :mod:`coahrs.body.movements`.
    frame : {"ENU", "NED"}
        Earth frame of every attitude, position and acceleration.
    seed : int, SeedSequence or None
        Split into independent streams: the movement (and heading), the mountings, and one per
        sensor for its noise and bias; the same seed gives the same session.
    sensor : SensorModel or None
        Error model of every sensor (default: the MTi of :class:`coahrs.sim.SensorModel`); each
        sensor draws its own bias direction and noise. None: ideal sensors.
    segment_length_m : float or dict
        Length of every segment, or per segment name (default 0.4 m).
    mounting : "random", "model" or dict
        Sensor → segment rotations: the model's where it gives one, else uniformly random
        (``"random"``) or none (``"model"``); or a dict of sensor name → ``[w, x, y, z]``.
    sensor_offset_m : dict, optional
        Sensor name → position on its segment (segment axes, m); default ``(0, −length/2, 0.05)``:
        halfway down, 5 cm to the right of the segment's axis.
    mag_disturbance : MagDisturbance, optional
        An extra field at one sensor only.
    field_norm, inclination_deg, gravity_mps2 : float
        As for :func:`coahrs.sim.simulate`.

    Returns
    -------
    ChainRecording
    """
    if not isinstance(model, BodyModel):
        raise ValueError(f"model must be a BodyModel, got model={type(model).__name__}")
    if frame not in ("NED", "ENU"):
        raise ValueError(f"frame must be 'NED' or 'ENU', got frame={frame!r}")
    if isinstance(seed, np.random.Generator):
        raise ValueError("seed must be an int, a SeedSequence or None, got a Generator")
    if mag_disturbance is not None and (not isinstance(mag_disturbance, MagDisturbance)
                                        or mag_disturbance.sensor not in model.sensors):
        raise ValueError(f"mag_disturbance must be a MagDisturbance at one of the model's sensors "
                         f"({', '.join(model.sensors)}), got mag_disturbance={mag_disturbance!r}")
    t = time_axis(duration_s, rate_hz)
    names = [s.name for s in model.segments]
    length = _per_name("segment_length_m", segment_length_m, names, (), lambda n: 0.4)
    if any(v <= 0 for v in length.values()):
        raise ValueError(f"segment_length_m must be positive, got segment_length_m={segment_length_m!r}")
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    ss_motion, ss_mount, *ss_sensors = ss.spawn(2 + len(model.segments))
    rng = np.random.default_rng(ss_motion)
    mounts = _mountings(model, mounting, np.random.default_rng(ss_mount))
    seg_of = {s.sensor: s.name for s in model.segments}
    offsets = _per_name("sensor_offset_m", sensor_offset_m, list(model.sensors), (3,),
                        lambda n: (0.0, -0.5 * float(length[seg_of[n]]), 0.05))

    # Upright, facing a random heading: X forwards, Y up, Z to the right, in ENU.
    psi = rng.uniform(0.0, 2.0 * np.pi)
    fwd, up = np.array([np.cos(psi), np.sin(psi), 0.0]), np.array([0.0, 0.0, 1.0])
    q_up = quat_from_matrix(np.column_stack([fwd, up, np.cross(fwd, up)]))
    mv = movements.movement(movement, model, rng)

    n = t.shape[0]
    phi, dphi, ddphi = _evaluate(mv.root, t)
    q_chain, om, dom = rotation_chain(_EYE[[2, 0, 1]], phi, dphi, ddphi)
    w_bob = 2.0 * np.pi * mv.bob_hz
    state = {model.root: (
        quat_mul(q_up, q_chain), quat_rotate(q_up, om), quat_rotate(q_up, dom),
        np.asarray(mv.origin_m) + (mv.velocity_mps * t)[:, None] * fwd + (mv.bob_m * np.sin(w_bob * t))[:, None] * up,
        (-mv.bob_m * w_bob**2 * np.sin(w_bob * t))[:, None] * up)}
    joint_quat, joint_angles = {}, {}
    for seg in model.order()[1:]:
        j = model.parent_joint(seg)
        conv = j.angle_convention()
        axes, signs = conv.factors()
        th, dth, ddth = _evaluate(_joint_profiles(conv, mv.joints[j.name]), t)
        q_rel, om_rel, dom_rel = rotation_chain(axes, th * signs, dth * signs, ddth * signs)
        joint_quat[j.name] = q_rel
        joint_angles[j.name] = np.rad2deg(th)
        q_p, w_p, dw_p, o_p, a_p = state[j.parent]
        r = quat_rotate(q_p, np.broadcast_to((0.0, -float(length[j.parent]), 0.0), (n, 3)))
        w_rel = quat_rotate(q_p, om_rel)
        state[seg] = (quat_mul(q_p, q_rel), w_p + w_rel, dw_p + quat_rotate(q_p, dom_rel) + np.cross(w_p, w_rel),
                      o_p + r, a_p + np.cross(dw_p, r) + np.cross(w_p, np.cross(w_p, r)))

    segments, sensors = {}, {}
    for k, s in enumerate(model.segments):
        q_s, w_s, dw_s, o_s, a_s = state[s.name]
        segments[s.name] = trajectory_from_attitude(t, q_s, a_s, o_s, rate_hz, "ENU").to_frame(frame)
        r = quat_rotate(q_s, np.broadcast_to(offsets[s.sensor], (n, 3)))
        acc = a_s + np.cross(dw_s, r) + np.cross(w_s, np.cross(w_s, r))
        traj = trajectory_from_attitude(t, quat_mul(q_s, mounts[s.sensor]), acc, o_s + r, rate_hz, "ENU").to_frame(frame)
        rec = simulate(traj, sensor=sensor, field_norm=field_norm, inclination_deg=inclination_deg,
                       gravity_mps2=gravity_mps2, seed=ss_sensors[k])
        if mag_disturbance is not None and mag_disturbance.sensor == s.sensor:
            d = mag_disturbance
            rec = add_mag_disturbance(rec, d.field, d.start_s, d.duration_s, axes=d.axes, ramp_s=d.ramp_s)
        sensors[s.sensor] = rec
    return ChainRecording(model, movement, t, float(rate_hz), frame, segments, joint_quat, joint_angles,
                          mounts, offsets, sensors)
