"""Human-like movements of a chain of segments, as analytic angle profiles: a walking leg (gait),
a reaching arm and a swinging pendulum.

A movement gives, for one seed, the root segment's motion (its rotation about its own Z, X, Y from
upright, and the path of its origin) and an angle profile for every degree of freedom of every
joint, each a :class:`Profile` with exact first and second derivatives, so that
:mod:`coahrs.body.sim_chain` computes angular rates and lever-arm accelerations without numerical
differentiation. The profiles are in *physical* terms for the first degree of freedom of a joint
(``flexion``: a rotation of the child about the segments' +Z, the ISB mediolateral axis pointing
right), and the chain simulator turns them into the joint's own convention.

Shapes, from textbook gait and reaching (not fitted to any data set):

- ``"gait"``: stride frequency 0.8–1.0 Hz; the root (thigh) flexes by 10° ± 22° about the hip; a
  knee flexes back by 5° with a 12° loading bump near 12 % of the stride and a 55° swing bump
  near 72 %; an ankle dorsiflexes by ±8° with a 15° plantarflexion push-off near 62 %; the hip
  moves forwards at 1.0–1.4 m/s with a 2 cm vertical bob at twice the stride frequency; minor
  degrees of freedom move by a few degrees at the stride frequency.
- ``"reach"``: reaching cycles of 2.5–4 s; the root (upper arm) flexes forwards from 15° to 55°
  about a fixed shoulder; an elbow extends from 100° to 30° as the hand goes out; a second degree
  of freedom (pronation) turns by 40°; further joints (a wrist) flex by ±15°.
- ``"pendulum"``: the root swings by 30° about a fixed pivot at 0.5–0.9 Hz (and 8° sideways); each
  joint's first degree of freedom by 25°, the others by 8°, at frequencies of 0.4–1.5 Hz.
- ``"varied"``: free movement that does not repeat itself (what functional calibration and clock
  synchronisation from the angular rates need): every angle of the root (by 20°, 12°, 12°) and of
  every joint (25° the first degree of freedom, 10° the others) is a sum of three sines of
  unrelated frequencies in 0.15–1.2 Hz, about a fixed pivot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

__all__ = ["MOVEMENTS", "Profile", "Movement", "movement"]

MOVEMENTS = ("gait", "reach", "pendulum", "varied")


@dataclass(frozen=True)
class Profile:
    """An angle in time, in degrees: ``offset + Σ a sin(2π f t + p) + Σ h exp(κ (cos(2π (f t − c)) − 1))``.

    Attributes
    ----------
    offset_deg : float
    sines : tuple of (amplitude_deg, freq_hz, phase_rad)
    bumps : tuple of (height_deg, freq_hz, centre_cycle, concentration)
        Periodic von Mises bumps: height ``h`` at the fraction ``c`` of each cycle, narrower as the
        concentration ``κ`` grows (width about ``1 / (2π √κ)`` of a cycle).
    """

    offset_deg: float = 0.0
    sines: Tuple[Tuple[float, float, float], ...] = ()
    bumps: Tuple[Tuple[float, float, float, float], ...] = ()

    def evaluate(self, t_s):
        """``(θ, θ̇, θ̈)`` at times ``t_s`` (``(N,)``), in rad, rad/s and rad/s²."""
        t = np.asarray(t_s, dtype=float)
        th = np.full(t.shape, float(self.offset_deg))
        d1 = np.zeros(t.shape)
        d2 = np.zeros(t.shape)
        for a, f, p in self.sines:
            w = 2.0 * np.pi * f
            th += a * np.sin(w * t + p)
            d1 += a * w * np.cos(w * t + p)
            d2 -= a * w * w * np.sin(w * t + p)
        for h, f, c, k in self.bumps:
            w = 2.0 * np.pi * f
            u = w * t - 2.0 * np.pi * c
            b = h * np.exp(k * (np.cos(u) - 1.0))
            th += b
            d1 += -k * w * np.sin(u) * b
            d2 += (k * k * w * w * np.sin(u) ** 2 - k * w * w * np.cos(u)) * b
        return np.deg2rad(th), np.deg2rad(d1), np.deg2rad(d2)


@dataclass(frozen=True)
class Movement:
    """One seed's movement of a chain.

    Attributes
    ----------
    root : (Profile, Profile, Profile)
        The root segment's rotation from upright about its own Z, then X, then Y (flexion,
        abduction, rotation for a limb segment).
    origin_m : (3,) tuple
        The root's origin (its proximal joint) at t = 0, ENU, m.
    velocity_mps : float
        Forward speed of the root's origin (along the direction the body faces), m/s.
    bob_m, bob_hz : float
        Vertical oscillation of the root's origin: amplitude (m) and frequency (Hz).
    joints : dict
        Joint name → tuple of one Profile per degree of freedom; the first in physical terms
        (rotation of the child about +Z), the others in the convention's own terms.
    """

    root: Tuple[Profile, Profile, Profile]
    origin_m: Tuple[float, float, float]
    velocity_mps: float
    bob_m: float
    bob_hz: float
    joints: dict


def _minor(rng, amp_deg, freq_hz):
    return Profile(0.0, ((amp_deg * rng.uniform(0.5, 1.0), freq_hz, rng.uniform(0, 2 * np.pi)),))


def _gait(model, rng, depth):
    f = rng.uniform(0.8, 1.0)
    root = (Profile(10.0, ((22.0, f, 0.5 * np.pi),)), _minor(rng, 4.0, f), _minor(rng, 5.0, f))
    profiles = {
        1: Profile(-5.0, (), ((-12.0, f, 0.15, 7.0), (-55.0, f, 0.72, 3.0))),     # knee: flexes backwards
        2: Profile(0.0, ((8.0, f, 0.0),), ((-15.0, f, 0.62, 8.0),)),             # ankle
    }
    joints = {}
    for j in model.joints:
        first = profiles.get(depth[j.child], _minor(rng, 10.0, f))
        joints[j.name] = (first,) + tuple(_minor(rng, 4.0, f) for _ in range(j.dof - 1))
    return Movement(root, (0.0, 0.0, 0.9), rng.uniform(1.0, 1.4), 0.02, 2.0 * f, joints)


def _reach(model, rng, depth):
    f = 1.0 / rng.uniform(2.5, 4.0)
    out = lambda lo, hi: Profile(0.5 * (lo + hi), ((0.5 * (hi - lo), f, -0.5 * np.pi),))  # noqa: E731 (lo → hi → lo)
    root = (out(15.0, 55.0), _minor(rng, 6.0, f), _minor(rng, 8.0, f))
    joints = {}
    for j in model.joints:
        d = depth[j.child]
        first = out(100.0, 30.0) if d == 1 else _minor(rng, 15.0, f)
        rest = (out(-10.0, 30.0),) if d == 1 and j.dof >= 2 else (_minor(rng, 5.0, f),)
        joints[j.name] = ((first,) + rest + tuple(_minor(rng, 5.0, f) for _ in range(j.dof - 2)))[: j.dof]
    return Movement(root, (0.0, 0.0, 1.4), 0.0, 0.0, 1.0, joints)


def _pendulum(model, rng, depth):
    f = rng.uniform(0.5, 0.9)
    root = (Profile(0.0, ((30.0, f, 0.0),)), _minor(rng, 8.0, f), _minor(rng, 3.0, f))
    joints = {}
    for j in model.joints:
        own = [Profile(0.0, ((25.0, rng.uniform(0.4, 1.5), rng.uniform(0, 2 * np.pi)),))]
        own += [_minor(rng, 8.0, rng.uniform(0.4, 1.5)) for _ in range(j.dof - 1)]
        joints[j.name] = tuple(own)
    return Movement(root, (0.0, 0.0, 2.0), 0.0, 0.0, 1.0, joints)


def _varied_angle(rng, amp_deg):
    return Profile(0.0, tuple((amp_deg * rng.uniform(0.5, 1.0), rng.uniform(0.15, 1.2), rng.uniform(0, 2 * np.pi))
                              for _ in range(3)))


def _varied(model, rng, depth):
    root = (_varied_angle(rng, 40.0), _varied_angle(rng, 25.0), _varied_angle(rng, 25.0))
    joints = {j.name: tuple(_varied_angle(rng, 15.0 if k == 0 else 6.0) for k in range(j.dof)) for j in model.joints}
    return Movement(root, (0.0, 0.0, 1.5), 0.0, 0.0, 1.0, joints)


_KINDS = {"gait": _gait, "reach": _reach, "pendulum": _pendulum, "varied": _varied}


def movement(kind, model, rng) -> Movement:
    """The :class:`Movement` ``kind`` (one of :data:`MOVEMENTS`) of ``model``'s chain, drawn with
    the NumPy Generator ``rng``; a joint's role (knee, ankle; elbow, wrist) is its depth from the
    root."""
    if kind not in _KINDS:
        raise ValueError(f"movement must be one of {', '.join(map(repr, MOVEMENTS))}, got movement={kind!r}")
    depth = {model.root: 0}
    for s in model.order()[1:]:
        depth[s] = depth[model.parent_joint(s).parent] + 1
    return _KINDS[kind](model, rng, depth)
