"""The heading offset through a joint in plain Python: the readable twin of ``core/src/joint_heading.c``.

Two sensors on the two segments of a joint, each estimated alone (6D: each heading drifts with its
gyroscope's bias; 9D: each heading follows its own field), disagree about the heading by an offset
``δ`` (rad) about the earth's vertical. The joint says what ``δ`` must be:

- a **hinge** (Laidig, Schauer, Seel 2017): its axis is one line, ``j_p`` fixed in the parent
  sensor's axes and ``j_c`` in the child's, so ``R_p j_p = R_z(δ) R_c j_c`` in the earth frame.
  Only the horizontal part of the axis says anything about ``δ``: each sample measures
  ``δ`` by the angle between the horizontal projections, with a weight ``|a_h| |b_h|`` that
  vanishes when the axis is vertical;
- a **2-DoF joint** (Laidig, Weygers, Seel 2022): ``j_p`` fixed in the parent, ``j_c`` in the child,
  at a constant angle ``γ``: ``(R_p j_p) · R_z(δ) (R_c j_c) = cos γ``. One scalar equation per
  sample, ``α cos δ + β sin δ + g = 0``, that the movement of the joint makes informative; it has
  two solutions at a single pose, so a windowed cost ``Σ (α cos δ + β sin δ + g)²`` (a 3×3
  quadratic form in ``(cos δ, sin δ, 1)``, exponentially forgotten) finds the global one, and
  the filter jumps there when it is clearly better than where the filter is;
- a **ball joint** constrains no heading: ``δ`` is held, its variance growing.

A two-state Kalman filter ``(δ, δ̇)`` tracks the offset (``δ̇``: the difference of the two
sensors' heading drift, their unlearned vertical gyro biases); each sample's constraint is one
scalar measurement. Where both sensors have a magnetometer and both fields are undisturbed, a weak
measurement pulls ``δ`` towards the parent's (the two fields agree): the constraint, much stronger
wherever the joint is excited, wins where the two disagree, and neither moves the other's sensor.

The residual of the constraint (for a hinge the elevations of the axis seen from the two sensors
apart: what no ``δ`` can fix, so the fields' pull on ``δ`` does not show in it; ``|angle − γ|`` at
``δ`` for a 2-DoF joint), low-passed, says when the joint is not what the model says: a hinge that
is a ball joint leaves its axes apart by more than the estimation errors.

The tests hold the C core to this within 1e-10; use :class:`coahrs.JointHeading` for real work.
"""

from __future__ import annotations

import math

from . import reference
from .reference_hinge_axes import MISMATCH as AXES_MISMATCH, READY, SOLVED, ReferenceHingeAxes

__all__ = ["ReferenceChain", "JOINT_TYPES", "JOINT_HEADING_DEFAULTS", "JOINT_HEADING_STATE_FIELDS", "ReferenceJointHeading",
           "FLAG_CONSTRAINED", "FLAG_ACQUIRED", "FLAG_JUMPED", "FLAG_MAG_USED", "FLAG_MISMATCH",
           "FLAG_SIGN_FLIPPED", "FLAG_AXES_ESTIMATED"]

#: The joint types, in the C enum's order (COAHRS_JOINT_HINGE = 0, ...).
JOINT_TYPES = ("hinge", "2dof", "ball")

FLAG_CONSTRAINED = 1 << 0   #: the constraint measured δ on this sample
FLAG_ACQUIRED = 1 << 1      #: δ is known (hinge: a first informative sample; 2-DoF: a global fit)
FLAG_JUMPED = 1 << 2        #: the windowed cost moved δ to its global minimum on this sample
FLAG_MAG_USED = 1 << 3      #: the two fields' agreement pulled δ on this sample
FLAG_MISMATCH = 1 << 4      #: the residual is above residual_limit: the joint is not of this type
FLAG_SIGN_FLIPPED = 1 << 5  #: the child axis' sign was turned (hinge: its tilt disagreed)
FLAG_AXES_ESTIMATED = 1 << 6  #: estimate_axes: axes estimated on the fly are in use

#: Parameters (C field names, SI units), their defaults and why (docs/body.md has the benchmark).
JOINT_HEADING_DEFAULTS = {
    # How far (rad) an axis seen from one sensor is from the other's, as the two inclinations and
    # the axes' calibration err (about 1-2 degrees each), and over how long (s) such errors hold:
    # consecutive samples are not independent measurements.
    "constraint_sigma": math.radians(2.0),
    "constraint_corr_time": 1.0,
    # Random walk of δ (rad/√s): not only the two gyroscopes' white noise (≈ 0.05 °/s/√Hz each):
    # a sensor's own heading corrections (its field taken as the new reference in a disturbance,
    # then recovering) move δ by tens of degrees within seconds. 1 °/√s follows them (simulated
    # hinge, 9D, 60-s disturbance: 2.08° at 0.05, 1.39° at 1; bench/joint_accuracy.py), and the
    # 6D figures do not depend on it between 0.05 and 1 (hinge 0.76°, 2-DoF 0.75-0.77°).
    # Of δ̇ (rad/s/√s): the vertical bias the sensors' own observers have not learned changes as
    # the segments turn.
    "heading_noise": math.radians(1.0),
    "rate_noise": math.radians(0.01),
    "rate_max": math.radians(10.0),          # bound on δ̇ (rad/s): consumer gyros' bias ≤ 5 °/s each
    "initial_rate_sigma": math.radians(1.0),  # prior on δ̇ (rad/s): the two biases' difference
    # 2-DoF acquisition: the window (s) of the cost, the data (s) it must hold at least, how often
    # (s) its minimum is looked for, and
    # when it is trusted: its best minimum below acquire_ratio times the best other one (30° or
    # more away), at least acquire_min_step (rad) from δ.
    "acquire_tau": 10.0,
    "acquire_min_time": 2.0,
    "acquire_period": 0.5,
    "acquire_ratio": 0.25,
    "acquire_min_step": math.radians(15.0),
    # The fields' agreement (rad, s): weak, so that a field that differs by several degrees from
    # sensor to sensor (indoors) does not pull a constrained δ far.
    "mag_sigma": math.radians(10.0),
    "mag_corr_time": 1.0,
    # Residual: low-pass (s) and the level (rad) above which the joint does not match its type:
    # a simulated hinge (60 s, MTi noise, 6D or 9D) reads 0.9-2.6° (median), a simulated ankle (a
    # ball joint) declared a hinge 4.3-6.3°, flagged on 66-100 % of its samples, the hinge never
    # (bench/joint_accuracy.py, mismatch table).
    "residual_tau": 1.0,
    "residual_limit": math.radians(4.0),
    # A hinge whose axis is within asin(√min_weight) ≈ 1.8° of vertical measures nothing.
    "min_weight": 1e-3,
    # estimate_axes (a hinge or a 2-DoF joint): a hinge's axes come from the two gyroscopes on the
    # fly (reference_hinge_axes.py; the chain feeds them, or set_axes), a 2-DoF joint's from the
    # caller (set_axes, ReferenceChain.set_joint_axes); nothing is measured before the first.
    # axes_window_tau and axes_ready_sigma are the hinge estimator's window_tau and ready_sigma.
    "estimate_axes": 0,
    "axes_window_tau": 60.0,
    "axes_ready_sigma": math.radians(1.0),
}

#: The state, in the C struct's order (all floats but the last three, which are counts/ints).
JOINT_HEADING_STATE_FIELDS = ("delta", "rate", "p00", "p01", "p11", "cost", "cost_weight", "acquire_elapsed",
                              "residual", "sign_evidence", "sign_weight", "child_sign", "settled_time", "parent_axis",
                              "child_axis", "cos_angle", "angle", "axes_known", "initialised", "acquired")

_SIGN_MIN_TILT2 = 0.003
_GRID = 72  # the 2-DoF cost is searched every 5 degrees, then refined by Newton steps


def _wrap(x):
    """``x`` (rad) into [−π, π)."""
    return x - 2.0 * math.pi * math.floor((x + math.pi) / (2.0 * math.pi))


def _rotate(q, v):
    """``R(q) v`` for a unit quaternion ``[w, x, y, z]`` (the C core's formula)."""
    w, x, y, z = q
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + (y * tz - z * ty),
            v[1] + w * ty + (z * tx - x * tz),
            v[2] + w * tz + (x * ty - y * tx))


def _lowpass_gain(dt, tau):
    return 1.0 - math.exp(-dt / tau)


class ReferenceJointHeading:
    """The heading offset ``δ`` of a child sensor through its joint, one sample at a time.

    Parameters
    ----------
    joint_type : {"hinge", "2dof", "ball"}
    parent_axis, child_axis : 3 floats
        ``j_p`` in the parent sensor's axes, ``j_c`` in the child's (unit vectors; a hinge's two
        with the signs that make them one direction, a 2-DoF joint's first and second axes).
    axis_angle : float
        ``γ`` (rad), the constant angle between a 2-DoF joint's two axes (π/2 for the usual
        perpendicular ones); unused otherwise.
    params : dict, optional
        Changes to :data:`JOINT_HEADING_DEFAULTS`.
    """

    def __init__(self, joint_type, parent_axis, child_axis, axis_angle=math.pi / 2, params=None):
        if joint_type not in JOINT_TYPES:
            raise ValueError(f"joint_type must be one of {JOINT_TYPES}, got {joint_type!r}")
        self.joint_type = joint_type
        self.p = dict(JOINT_HEADING_DEFAULTS)
        self.p.update(params or {})
        if self.p["estimate_axes"] and joint_type == "ball":
            raise ValueError("estimate_axes is for a hinge or a 2-DoF joint, got joint_type='ball'")
        self.given_parent_axis = tuple(float(v) / math.sqrt(sum(u * u for u in parent_axis)) for v in parent_axis)
        self.given_child_axis = tuple(float(v) / math.sqrt(sum(u * u for u in child_axis)) for v in child_axis)
        self.given_cos_angle = math.cos(axis_angle)
        self.given_angle = math.acos(self.given_cos_angle)
        self.reset()

    def restart(self):
        """A fault at either sensor (``coahrs_joint_heading_restart``): δ, its window and the
        residual anew; the axes and the hinge's relative axis sign kept."""
        self.delta = 0.0
        self.rate = 0.0
        self.p00 = math.pi * math.pi
        self.p01 = 0.0
        self.p11 = self.p["initial_rate_sigma"] ** 2
        self.cost = [0.0] * 6        # m00 m01 m02 m11 m12 m22 of Σ λ u uᵀ, u = (α, β, g)
        self.cost_weight = 0.0       # Σ λ 1: how much the window holds (samples)
        self.acquire_elapsed = 0.0
        self.residual = 0.0
        self.settled_time = 0.0      # since δ was acquired, jumped or its sign turned (s)
        self.initialised = 0
        self.acquired = 0

    def reset(self):
        self.restart()
        self.sign_evidence = 0.0     # Σ λ a_z b_z of a hinge
        self.sign_weight = 0.0       # Σ λ (a_z² + b_z²) / 2
        self.child_sign = 1.0
        self.parent_axis = self.given_parent_axis  # the axes in use (estimate_axes: the last ones set)
        self.child_axis = self.given_child_axis
        self.cos_angle = self.given_cos_angle    # γ in use (2-DoF; estimate_axes: the last one set)
        self.angle = self.given_angle
        self.axes_known = 0 if self.p["estimate_axes"] else 1

    # -- the Kalman filter of (δ, δ̇) ---------------------------------------------------------
    def _predict(self, dt):
        p = self.p
        self.delta = _wrap(self.delta + self.rate * dt)
        # P ← F P Fᵀ + Q dt, F = [[1, dt], [0, 1]]
        p00 = self.p00 + dt * (2.0 * self.p01 + dt * self.p11) + p["heading_noise"] ** 2 * dt
        p01 = self.p01 + dt * self.p11
        p11 = self.p11 + p["rate_noise"] ** 2 * dt
        self.p00, self.p01, self.p11 = p00, p01, p11

    def _measure(self, innovation, h, variance):
        """One scalar measurement ``z − h(x) = innovation`` with ``∂h/∂δ = h``, ``∂h/∂δ̇ = 0``."""
        s = h * h * self.p00 + variance
        k0 = self.p00 * h / s
        k1 = self.p01 * h / s
        self.delta = _wrap(self.delta + k0 * innovation)
        rate = self.rate + k1 * innovation
        rmax = self.p["rate_max"]
        self.rate = rmax if rate > rmax else (-rmax if rate < -rmax else rate)
        p00 = (1.0 - k0 * h) * self.p00
        p01 = (1.0 - k0 * h) * self.p01
        p11 = self.p11 - k1 * h * self.p01
        self.p00, self.p01, self.p11 = p00, p01, p11

    # -- the 2-DoF windowed cost --------------------------------------------------------------
    def _cost_at(self, d):
        m = self.cost
        c, s = math.cos(d), math.sin(d)
        return (m[0] * c * c + 2.0 * m[1] * c * s + 2.0 * m[2] * c + m[3] * s * s + 2.0 * m[4] * s + m[5])

    def _global_minimum(self):
        """``(δ*, cost at δ*, best other local minimum ≥ 30° away, or the largest cost)``."""
        costs = [self._cost_at(2.0 * math.pi * k / _GRID) for k in range(_GRID)]
        best = 0
        for k in range(1, _GRID):
            if costs[k] < costs[best]:
                best = k
        other = -1.0
        for k in range(_GRID):
            if costs[k] <= costs[(k - 1) % _GRID] and costs[k] <= costs[(k + 1) % _GRID]:
                if abs(((k - best + _GRID // 2) % _GRID) - _GRID // 2) >= _GRID // 12:
                    if other < 0.0 or costs[k] < other:
                        other = costs[k]
        if other < 0.0:  # one minimum only: it must stand out against the largest cost
            for k in range(_GRID):
                if costs[k] > other:
                    other = costs[k]
        d = 2.0 * math.pi * best / _GRID
        m = self.cost
        for _ in range(3):  # Newton on the cost's derivative
            c, s = math.cos(d), math.sin(d)
            g1 = 2.0 * ((m[3] - m[0]) * c * s + m[1] * (c * c - s * s) - m[2] * s + m[4] * c)
            g2 = 2.0 * ((m[3] - m[0]) * (c * c - s * s) - 4.0 * m[1] * c * s - m[2] * c - m[4] * s)
            if g2 <= 0.0:
                break
            d = d - g1 / g2
        return _wrap(d), self._cost_at(d), other

    # -- one sample ---------------------------------------------------------------------------
    def update(self, q_parent, q_child, dt, delta_target=None):
        """One sample: ``q_parent`` the parent sensor's attitude already in the chain's heading,
        ``q_child`` the child's own (``[w, x, y, z]``, sensor → earth), ``dt`` (s) since the last
        sample, ``delta_target`` the parent's δ (rad) where both sensors' fields are undisturbed
        (None otherwise). Returns the COAHRS_JOINT_FLAG_* bits; :attr:`delta` is then the offset
        to apply, ``R_z(δ) ⊗ q_child``."""
        p = self.p
        flags = 0
        if not (dt > 0.0 and math.isfinite(dt)):
            dt = 0.0
        if delta_target is not None and not math.isfinite(delta_target):
            delta_target = None
        if self.initialised and dt > 0.0:
            self._predict(dt)
        if not all(math.isfinite(v) for v in q_parent) or not all(math.isfinite(v) for v in q_child) or dt <= 0.0:
            return self._flags(flags)
        a = _rotate(q_parent, self.parent_axis)
        b0 = _rotate(q_child, self.child_axis)
        sgn = self.child_sign
        b0 = (sgn * b0[0], sgn * b0[1], sgn * b0[2])
        corr = p["constraint_sigma"] ** 2 * p["constraint_corr_time"] / dt
        if not self.axes_known:
            pass  # no axes yet: nothing measured, as for a ball joint
        elif self.joint_type == "hinge":
            f, b0 = self._hinge(a, b0, dt, corr)
            flags |= f
        elif self.joint_type == "2dof":
            flags |= self._two_dof(a, b0, dt, corr)
        if delta_target is not None and self.initialised:
            # the fields are used only where they agree with δ within two of their and δ's standard
            # deviations: a field that disagrees with the constraint does not pull against it
            nu = _wrap(delta_target - self.delta)
            if nu * nu <= 4.0 * (p["mag_sigma"] * p["mag_sigma"] + self.p00):
                self._measure(nu, 1.0, p["mag_sigma"] ** 2 * p["mag_corr_time"] / dt)
                flags |= FLAG_MAG_USED
        if delta_target is not None and not self.initialised:
            self.delta = _wrap(delta_target)
            self.p00 = p["mag_sigma"] ** 2
            self.initialised = 1
            flags |= FLAG_MAG_USED
        if self.joint_type != "ball" and self.axes_known:
            c, s = math.cos(self.delta), math.sin(self.delta)
            b = (c * b0[0] - s * b0[1], s * b0[0] + c * b0[1], b0[2])
            dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
            dot = 1.0 if dot > 1.0 else (-1.0 if dot < -1.0 else dot)
            if self.joint_type == "hinge":
                # what no δ can fix, the two ends' elevations apart (so the fields' pull on δ, which
                # turns the horizontal parts, does not show here)
                az = 1.0 if a[2] > 1.0 else (-1.0 if a[2] < -1.0 else a[2])
                bz = 1.0 if b0[2] > 1.0 else (-1.0 if b0[2] < -1.0 else b0[2])
                r = abs(math.asin(az) - math.asin(bz))
            else:
                r = abs(math.acos(dot) - self.angle)
            self.residual += _lowpass_gain(dt, p["residual_tau"]) * (r - self.residual)
        if self.acquired:
            self.settled_time += dt
        return self._flags(flags)

    def _flags(self, flags):
        if self.acquired:
            flags |= FLAG_ACQUIRED
        if self.p["estimate_axes"] and self.axes_known:
            flags |= FLAG_AXES_ESTIMATED
        # the residual has settled: the sensors' own estimates converge over their first seconds too
        if self.acquired and self.settled_time >= 3.0 * self.p["residual_tau"] and self.residual > self.p["residual_limit"]:
            flags |= FLAG_MISMATCH
        return flags

    def _hinge(self, a, b0, dt, corr):
        p = self.p
        flags = 0
        lam = math.exp(-dt / p["acquire_tau"])
        self.sign_evidence = lam * self.sign_evidence + a[2] * b0[2]
        self.sign_weight = lam * self.sign_weight + 0.5 * (a[2] * a[2] + b0[2] * b0[2])
        # a tilted axis whose two ends tilt oppositely: the child axis has the other sign
        # (only once the window holds a tilt worth it: a mean a_z² of 0.003 over a tenth of it, as an
        # axis 10° from horizontal for that long, 0.1 sin² 10° ≈ 0.003)
        if self.sign_weight > 0.0 and self.sign_evidence < -0.5 * self.sign_weight \
                and self.sign_weight * dt > _SIGN_MIN_TILT2 * p["acquire_tau"]:
            self.child_sign = -self.child_sign
            self.sign_evidence = -self.sign_evidence
            b0 = (-b0[0], -b0[1], -b0[2])
            if self.initialised:
                self.delta = _wrap(self.delta + math.pi)  # the axis' other end: δ turns by half a turn
            self.residual = 0.0  # what was low-passed before belonged to the other sign
            self.settled_time = 0.0
            flags |= FLAG_SIGN_FLIPPED
        return self._hinge_measure(a, b0, dt, corr, flags)

    def _hinge_measure(self, a, b0, dt, corr, flags):
        """``(flags, b0)``: b0 with the child's sign as it is after the measurement."""
        p = self.p
        c, s = math.cos(self.delta), math.sin(self.delta)
        bx, by = c * b0[0] - s * b0[1], s * b0[0] + c * b0[1]
        w = math.sqrt((a[0] * a[0] + a[1] * a[1]) * (bx * bx + by * by))
        if w < p["min_weight"]:
            return flags, b0
        e = math.atan2(bx * a[1] - by * a[0], bx * a[0] + by * a[1])
        if self.initialised and not self.acquired and (e > math.pi / 2.0 or e < -math.pi / 2.0):
            # δ came from the fields, the axes' relative sign not yet from the constraint (axes
            # estimated on the fly have none): the sign that agrees with the fields is taken,
            # rather than turning δ by half a turn against them
            self.child_sign = -self.child_sign
            self.sign_evidence = -self.sign_evidence
            b0 = (-b0[0], -b0[1], -b0[2])
            e = _wrap(e + math.pi)
            flags |= FLAG_SIGN_FLIPPED
        if not self.initialised:
            self.delta = _wrap(self.delta + e)
            self.p00 = corr * dt / p["constraint_corr_time"] / (w * w)
            self.initialised = 1
            self.acquired = 1
            return flags | FLAG_CONSTRAINED, b0
        self._measure(e, 1.0, corr / (w * w))
        self.acquired = 1
        return flags | FLAG_CONSTRAINED, b0

    def _two_dof(self, a, b0, dt, corr):
        p = self.p
        flags = 0
        # u = (α, β, g): a · R_z(δ) b0 − cos γ = α cos δ + β sin δ + g (absolute δ: the window's
        # cost needs no re-basing as δ moves)
        al = a[0] * b0[0] + a[1] * b0[1]
        be = a[1] * b0[0] - a[0] * b0[1]
        g = a[2] * b0[2] - self.cos_angle
        lam = math.exp(-dt / p["acquire_tau"])
        m = self.cost
        u = (al, be, g)
        m[0] = lam * m[0] + u[0] * u[0]
        m[1] = lam * m[1] + u[0] * u[1]
        m[2] = lam * m[2] + u[0] * u[2]
        m[3] = lam * m[3] + u[1] * u[1]
        m[4] = lam * m[4] + u[1] * u[2]
        m[5] = lam * m[5] + u[2] * u[2]
        self.cost_weight = lam * self.cost_weight + 1.0
        self.acquire_elapsed += dt
        if self.acquire_elapsed >= p["acquire_period"] and self.cost_weight * dt >= p["acquire_min_time"]:
            self.acquire_elapsed = 0.0
            d, best, other = self._global_minimum()
            if other > 0.0 and best < p["acquire_ratio"] * other:
                if not self.acquired or abs(_wrap(d - self.delta)) > p["acquire_min_step"]:
                    self._acquire_at(d, p["constraint_sigma"] ** 2)
                    flags |= FLAG_JUMPED
                self.acquired = 1
                self.initialised = 1
        if not self.initialised:
            return flags
        c, s = math.cos(self.delta), math.sin(self.delta)
        e = al * c + be * s + g
        h = be * c - al * s            # ∂e/∂δ
        self._measure(-e, h, corr)
        return flags | FLAG_CONSTRAINED

    def apply(self, q_child):
        """``R_z(δ) ⊗ q_child``: the child's attitude in the parent's heading."""
        half = 0.5 * self.delta
        a = (math.cos(half), 0.0, 0.0, math.sin(half))
        b = q_child
        return (a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0])

    def set_axes(self, parent_axis, child_axis, axis_angle=math.pi / 2):
        """The axes to use from now on (estimate_axes), and a 2-DoF joint's γ between them (rad;
        ignored for a hinge): δ, the sign evidence and the child's sign kept."""
        if self.joint_type == "2dof" and not (0.0 <= axis_angle <= math.pi):
            raise ValueError(f"axis_angle must be within [0, pi] rad, got {axis_angle!r}")
        u = []
        for a in (parent_axis, child_axis):
            n2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
            if not (n2 > 0.0 and math.isfinite(n2)):
                raise ValueError(f"an axis must be finite and not zero, got {tuple(a)}")
            n = math.sqrt(n2)
            u.append(tuple(float(v) / n for v in a))
        self.parent_axis, self.child_axis = u
        if self.joint_type == "2dof":
            self.cos_angle = math.cos(axis_angle)
            self.angle = math.acos(self.cos_angle)
        self.axes_known = 1

    def set_delta(self, delta, sigma):
        """δ from outside, acquired now with standard deviation ``sigma`` (rad)."""
        if not math.isfinite(delta) or not (sigma > 0.0 and math.isfinite(sigma)):
            raise ValueError(f"delta must be finite and sigma positive, got {delta!r}, {sigma!r}")
        self._acquire_at(_wrap(delta), sigma * sigma)

    def _acquire_at(self, delta, variance):
        """δ known now (``acquire_at``): δ̇ restarts with its prior, the residual and settling anew."""
        self.delta = delta
        self.rate = 0.0
        self.p00 = variance
        self.p01 = 0.0
        self.p11 = self.p["initial_rate_sigma"] ** 2
        self.residual = 0.0
        self.settled_time = 0.0
        self.initialised = 1
        self.acquired = 1

    @property
    def delta_sigma(self):
        """The standard deviation of δ (rad)."""
        return math.sqrt(self.p00 if self.p00 > 0.0 else 0.0)

    @property
    def state(self):
        return {k: (list(self.cost) if k == "cost" else getattr(self, k)) for k in JOINT_HEADING_STATE_FIELDS}

    @state.setter
    def state(self, value):
        for k in JOINT_HEADING_STATE_FIELDS:
            v = value[k]
            setattr(self, k, list(v) if k == "cost" else (tuple(v) if k.endswith("_axis") else v))


class ReferenceChain:
    """The chain of ``core/src/chain.c``: sensors on a tree (``parents[i] < i``, −1 for a root),
    each its own :class:`coahrs.reference.ExtendedReferenceObserver`, each joint a
    :class:`ReferenceJointHeading` (``joints[i]``: ``(joint_type, parent_axis, child_axis,
    axis_angle)`` or None for a ball joint; ignored for roots; a hinge with axes None has them
    estimated on the fly from the two gyroscopes, :class:`ReferenceHingeAxes`; a 2-DoF joint with
    axes None measures nothing until :meth:`set_joint_axes`).

    Per step: every observer, then in tree order each joint from the parent's attitude in the
    chain's heading; a joint nothing has measured yet takes its parent's offset (the two own
    headings taken to agree, as two fields do); where both sensors' fields are trusted, the
    parent's offset is the joint's target."""

    _UNTRUSTED = reference.FLAG_NO_MAG | reference.FLAG_MAG_DISTURBED | reference.FLAG_UNINITIALISED
    _ATTITUDE_FAULT = (reference.FLAG_BAD_GYR | reference.FLAG_BAD_DT | reference.FLAG_GYR_SATURATED | reference.FLAG_GAP
                       | reference.FLAG_INITIALISED | reference.FLAG_UNINITIALISED)

    def __init__(self, parents, sensor_params, joints, joint_params=None):
        self.parents = list(parents)
        self.sensors = [reference.ExtendedReferenceObserver(dict(sensor_params)) for _ in self.parents]
        self.joints, self.axes = [], []
        for j in joints:
            kind, pa, ca, angle = j if j is not None else ("ball", (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), math.pi / 2)
            jp = dict(joint_params or {})
            if pa is None or ca is None:
                pa, ca, jp["estimate_axes"] = (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), 1
            self.joints.append(ReferenceJointHeading(kind, pa, ca, angle, jp))
            self.axes.append(ReferenceHingeAxes({"window_tau": self.joints[-1].p["axes_window_tau"],
                                                 "ready_sigma": self.joints[-1].p["axes_ready_sigma"]}))
        self.quat = [(1.0, 0.0, 0.0, 0.0) for _ in self.parents]
        self.sensor_flags = [0] * len(self.parents)
        self.joint_flags = [0] * len(self.parents)

    def _trusted(self, i, mag):
        return mag is not None and not (self.sensor_flags[i] & self._UNTRUSTED) and not self.sensors[i].heading_pending

    def update(self, gyr, acc, mag, dt):
        """One step: ``gyr``, ``acc`` (and ``mag`` or None) one row per sensor."""
        for i, obs in enumerate(self.sensors):
            self.sensor_flags[i] = obs.update(gyr[i], acc[i], None if mag is None else mag[i], dt)
        for i, p in enumerate(self.parents):
            q = tuple(float(v) for v in self.sensors[i].quat)
            if p < 0:
                self.quat[i] = q
                self.joint_flags[i] = 0
                continue
            jh = self.joints[i]
            parent_delta = 0.0 if self.parents[p] < 0 else self.joints[p].delta
            axes_flags = 0
            if jh.p["estimate_axes"] and jh.joint_type == "hinge":
                f = self.axes[i].update(gyr[p], gyr[i], dt)
                # rates no hinge explains: the joint is not one, whether its axes were trusted before or not
                axes_flags = FLAG_MISMATCH if f & AXES_MISMATCH else 0
                if f & READY and (f & SOLVED or not jh.axes_known):
                    jh.set_axes(self.axes[i].parent_axis, self.axes[i].child_axis)
            if (self.sensor_flags[i] | self.sensor_flags[p]) & self._ATTITUDE_FAULT:
                jh.restart()   # the two own headings' relation may have jumped: δ is found again
            if not jh.initialised:
                jh.delta = parent_delta
            if not ((self.sensor_flags[i] | self.sensor_flags[p]) & reference.FLAG_UNINITIALISED):
                agree = self._trusted(i, mag) and self._trusted(p, mag)
                self.joint_flags[i] = jh.update(self.quat[p], q, dt, parent_delta if agree else None)
            else:
                self.joint_flags[i] = 0
            self.joint_flags[i] |= axes_flags
            self.quat[i] = jh.apply(q)

    def update_fitting(self, fits, gyr, acc, mag, dt):
        """One step, then each 2-DoF axes fit (``coahrs_chain_update_fitting``): ``fits`` are
        :class:`coahrs.reference_two_dof_axes.ReferenceTwoDofAxes`."""
        self.update(gyr, acc, mag, dt)
        for fa in fits:
            i = fa.sensor
            if not (0 <= i < len(self.parents)) or self.parents[i] < 0 or self.joints[i].joint_type != "2dof":
                continue
            p = self.parents[i]
            if (self.sensor_flags[p] | self.sensor_flags[i]) & self._ATTITUDE_FAULT:
                fa.restart()   # the two own headings' relation may have jumped
                continue
            # the fit wants each sensor's own attitude: the chain's heading taken off again
            if fa.update(gyr[p], gyr[i], self.sensors[p].quat, self.sensors[i].quat, dt) & fa.DUE:
                r = fa.solve(mag is None)
                if r & fa.ACCEPTED:
                    pa, ca, offset, angle = fa.fit[:4]
                    self.set_joint_axes(i, tuple(pa), tuple(ca), angle)
                    if r & fa.FIRST and mag is None:   # 6D: the fit's offset is δ at once
                        parent_delta = 0.0 if self.parents[p] < 0 else self.joints[p].delta
                        self.set_joint_delta(i, parent_delta + offset, fa.p["delta_sigma"])

    def set_joint_axes(self, sensor, parent_axis, child_axis, axis_angle):
        """The axes (and a 2-DoF joint's γ, rad) of the joint to ``sensor``'s parent from the next
        step on (``coahrs_chain_set_joint_axes``)."""
        self._settable_joint(sensor).set_axes(parent_axis, child_axis, axis_angle)

    def set_joint_delta(self, sensor, delta, sigma):
        """δ of the joint to ``sensor``'s parent from outside (``coahrs_chain_set_joint_delta``)."""
        self._settable_joint(sensor).set_delta(delta, sigma)

    def _settable_joint(self, sensor):
        """The joint to ``sensor``'s parent where it is a hinge or a 2-DoF joint (``settable_joint``)."""
        if not (0 <= sensor < len(self.parents)) or self.parents[sensor] < 0 or self.joints[sensor].joint_type == "ball":
            raise ValueError(f"sensor {sensor} has no hinge or 2-DoF joint to its parent")
        return self.joints[sensor]

