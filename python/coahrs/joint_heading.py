"""Heading that agrees across sensors through their joints, over the C core.

Each sensor estimated alone has its own heading: without magnetometers it drifts with the
gyroscope's bias, with them it follows the field at that sensor (indoors not the same at two
sensors). A joint constrains the heading offset ``δ`` between its two sensors
(``core/include/coahrs/joint_heading.h``; readable twin :mod:`coahrs.reference_joint`):

- ``"hinge"`` (Laidig, Schauer, Seel 2017): the axis is one line seen from both sensors;
- ``"2dof"`` (Laidig, Weygers, Seel 2022): the two axes keep a constant angle;
- ``"ball"``: nothing: ``δ`` is held (its uncertainty grows), or follows the two fields where
  both are undisturbed.

:func:`heading_offsets` runs one joint over two sensors' attitudes (causal; ``smooth=True`` adds
a backward pass and fuses the two, for whole recordings); :func:`estimate_chain` runs a tree of
sensors through the C chain (``core/include/coahrs/chain.h``), one step for all sensors, each
sensor's observer and each joint's offset together, as on a microcontroller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core as core
from .arguments import describe, positive
from .observer import core_params, time_steps
from .quaternion import quat_mul

__all__ = ["JOINT_TYPES", "FLAG_ACQUIRED", "FLAG_MISMATCH", "FLAG_AXES_ESTIMATED", "JointOffsets", "ChainEstimate", "ChainObserver", "joint_params", "heading_offsets",
           "apply_heading", "estimate_chain"]

#: The joint types, in the core's order.
JOINT_TYPES = ("hinge", "2dof", "ball")

FLAG_ACQUIRED = core.JOINT_FLAG_ACQUIRED
FLAG_MISMATCH = core.JOINT_FLAG_MISMATCH
FLAG_AXES_ESTIMATED = core.JOINT_FLAG_AXES_ESTIMATED

_DEFAULTS = core.default_joint_params()


def _axis(name, value):
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 numbers (a direction in the sensor's axes), got {describe(value)}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)) or not np.linalg.norm(v) > 0:
        raise ValueError(f"{name} must be 3 finite numbers, not all zero (a direction in the sensor's axes), "
                         f"got {describe(value)}")
    return tuple(float(x) for x in v / np.linalg.norm(v))


def joint_params(joint, parent_axis=(0.0, 0.0, 1.0), child_axis=(0.0, 0.0, 1.0), *, axis_angle_deg=90.0,
                 **params) -> dict:
    """The C core's parameters of one joint (``CoahrsJointParams`` names, SI units).

    Parameters
    ----------
    joint : {"hinge", "2dof", "ball"}
    parent_axis, child_axis : 3 floats
        The joint's axis (hinge; the same direction seen from both) or its first and second axes
        (2-DoF) in the parent and the child *sensor's* axes.
    axis_angle_deg : float
        The constant angle between a 2-DoF joint's two axes (90 for the usual perpendicular ones).
    **params
        Any other field of ``CoahrsJointParams`` (``coahrs._core.default_joint_params()``), in SI
        units (angles in rad, times in s). ``estimate_axes=1``: the axes are not known
        (``parent_axis``, ``child_axis`` and ``axis_angle_deg`` ignored) and the joint measures
        nothing until they are. A hinge's are estimated on the fly from the two gyroscopes
        (``core/include/coahrs/hinge_axes.h``, Seel 2012 without a buffer) and used once trusted
        (``axes_ready_sigma``, default 1°), within 1–3 s of varied movement; it needs both
        gyroscopes: :func:`estimate_chain`, :class:`ChainObserver`. A 2-DoF joint's are fitted in
        the chain too, on the last 30 s of both sensors' rates and own attitudes
        (``core/include/coahrs/two_dof_axes.h``, Laidig 2022; the first fit at 2 s of data,
        then every 10 s), or set by the caller (:meth:`ChainObserver.set_joint_axes`).
    """
    if joint not in JOINT_TYPES:
        raise ValueError(f"joint must be one of {', '.join(map(repr, JOINT_TYPES))}, got joint={joint!r}")
    unknown = sorted(set(params) - set(_DEFAULTS) - {"type", "parent_axis", "child_axis", "axis_angle"})
    if unknown:
        raise ValueError(f"unknown joint parameter {unknown[0]!r}; they are: {', '.join(sorted(_DEFAULTS))}")
    try:
        angle = float(axis_angle_deg)
    except (TypeError, ValueError):
        raise ValueError(f"axis_angle_deg must be a number of degrees, got {describe(axis_angle_deg)}") from None
    if not 0.0 <= angle <= 180.0:
        raise ValueError(f"axis_angle_deg must be in [0, 180], got axis_angle_deg={angle!r}")
    out = dict(params, type=JOINT_TYPES.index(joint), parent_axis=_axis("parent_axis", parent_axis),
               child_axis=_axis("child_axis", child_axis), axis_angle=np.deg2rad(angle))
    core.JointHeading(out)  # the core's range check: a ValueError naming the field
    return out


@dataclass
class JointOffsets:
    """The heading offset of one joint over a recording (:func:`heading_offsets`).

    Attributes
    ----------
    delta_rad : ndarray (N,)
        ``δ``: the child's attitude in the parent's heading is ``R_z(δ) ⊗ q_child``.
    delta_sigma_deg : ndarray (N,)
        Its standard deviation (deg): small where the constraint measures it, growing where not.
    residual_deg : ndarray (N,)
        The constraint's low-passed residual (deg): the elevations of the axis seen from the two
        sensors apart (hinge: what no heading offset can fix), the departure from the axes' angle
        (2-DoF); a few degrees at most for a joint of its type.
    flags : ndarray (N,) uint32
        ``coahrs._core.JOINT_FLAG_*`` bits.
    """

    delta_rad: np.ndarray
    delta_sigma_deg: np.ndarray
    residual_deg: np.ndarray
    flags: np.ndarray

    @property
    def mismatch(self) -> np.ndarray:
        """Samples where the residual says the joint is not of its type (above ``residual_limit``)."""
        return (self.flags & FLAG_MISMATCH) != 0


def _quat_rows(name, q, n=None):
    arr = np.ascontiguousarray(q, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 4 or (n is not None and arr.shape[0] != n):
        raise ValueError(f"{name} must be shaped (N, 4){'' if n is None else f' with N = {n}'}, got shape {arr.shape}")
    return arr


def _one_pass(params, qp, qc, dt, target):
    jh = core.JointHeading(params)
    return jh.update_batch(qp, qc, dt, target)


def heading_offsets(q_parent, q_child, *, params, dt_s, delta_target_rad=None, smooth=False) -> JointOffsets:
    """One joint's heading offset over two sensors' attitudes.

    Parameters
    ----------
    q_parent, q_child : array_like (N, 4)
        The two sensors' attitudes (sensor → earth, ``[w, x, y, z]``), each estimated alone; the
        parent's already in the heading the child should share.
    params : dict
        :func:`joint_params`.
    dt_s : float or array_like (N,)
        Time steps (s).
    delta_target_rad : array_like (N,), optional
        Where both sensors' fields are undisturbed, the parent's offset (0 for a root); NaN where
        not. None: no field (6D).
    smooth : bool
        Also run backwards in time and fuse the two passes by their variances (whole recordings).
    """
    if params.get("estimate_axes"):
        raise ValueError("params has estimate_axes: the axes are estimated from the two gyroscopes, which "
                         "heading_offsets does not see; use estimate_chain or ChainObserver, or give the axes")
    qp = _quat_rows("q_parent", q_parent)
    n = qp.shape[0]
    qc = _quat_rows("q_child", q_child, n)
    dt = np.ascontiguousarray(np.broadcast_to(np.asarray(dt_s, dtype=np.float64), (n,)))
    target = (np.full(n, np.nan) if delta_target_rad is None
              else np.ascontiguousarray(np.broadcast_to(np.asarray(delta_target_rad, dtype=np.float64), (n,))))
    d, flags, res, sig = _one_pass(params, qp, qc, dt, target)
    if smooth and n > 1:
        # backwards: sample i follows i+1 after dt[i+1]
        dt_b = np.concatenate([dt[1:], dt[-1:]])[::-1].copy()
        db, fb, rb, sb = (a[::-1] for a in _one_pass(params, qp[::-1].copy(), qc[::-1].copy(), dt_b,
                                                    target[::-1].copy()))
        vf, vb = sig ** 2, sb ** 2
        w = np.where(vf + vb > 0, vf / np.maximum(vf + vb, 1e-300), 0.5)
        diff = np.angle(np.exp(1j * (db - d)))
        d = np.angle(np.exp(1j * (d + w * diff)))
        sig = np.sqrt(vf * vb / np.maximum(vf + vb, 1e-300))
        res = np.minimum(res, rb)
        flags = flags | (fb & FLAG_ACQUIRED)
    return JointOffsets(np.asarray(d), np.rad2deg(sig), np.rad2deg(res), np.asarray(flags))


def apply_heading(q_child, delta_rad) -> np.ndarray:
    """``R_z(δ) ⊗ q_child``: attitudes ``(N, 4)`` turned by ``δ`` (rad) about the earth's vertical."""
    d = np.asarray(delta_rad, dtype=np.float64)
    rz = np.stack([np.cos(0.5 * d), np.zeros_like(d), np.zeros_like(d), np.sin(0.5 * d)], axis=-1)
    return quat_mul(rz, np.asarray(q_child, dtype=np.float64))


@dataclass
class ChainEstimate:
    """Every sensor of a chain in one heading (:func:`estimate_chain`).

    Attributes
    ----------
    quat : ndarray (N, S, 4)
        Each sensor's attitude (sensor → earth), the root's heading shared by all.
    delta_rad, residual_deg, delta_sigma_deg : ndarray (N, S)
        Each sensor's offset from its own heading, its joint's constraint residual and the
        offset's standard deviation (0 for roots).
    joint_flags, sensor_flags : ndarray (N, S) uint32
        ``coahrs._core.JOINT_FLAG_*`` of each joint, ``coahrs._core.FLAG_*`` of each sensor's observer.
    """

    quat: np.ndarray
    delta_rad: np.ndarray
    residual_deg: np.ndarray
    joint_flags: np.ndarray
    sensor_flags: np.ndarray
    delta_sigma_deg: np.ndarray = None
    #: Each joint's axes at the end, ``(parent_axis, child_axis)`` in the two sensors' axes (the
    #: given ones, or with ``estimate_axes`` the last trusted estimate; None before one is), and
    #: their standard deviation (deg; NaN where given). One entry per sensor, None for roots.
    axes: list = None
    axes_sigma_deg: np.ndarray = None

    @property
    def mismatch(self) -> np.ndarray:
        return (self.joint_flags & FLAG_MISMATCH) != 0


def _chain_layout(parents, joints, s):
    if s < 1 or s > core.CHAIN_MAX_SENSORS:
        raise ValueError(f"a chain has 1 to {core.CHAIN_MAX_SENSORS} sensors, got {s}")
    parents = [int(p) for p in parents]
    if len(parents) != s or any(not -1 <= p < i for i, p in enumerate(parents)):
        raise ValueError(f"parents must give each sensor's parent index (-1 for a root), a parent before its "
                         f"children, got parents={parents!r}")
    joints = list(joints)
    if len(joints) != s:
        raise ValueError(f"joints must have one entry per sensor ({s}), got {len(joints)}")
    return parents, [joint_params("ball") if j is None else dict(j) for j in joints]


class ChainObserver:
    """A chain streamed one time step at a time (the C chain; :func:`estimate_chain` in one call).

    Parameters
    ----------
    parents, joints
        As for :func:`estimate_chain`.
    rate_hz : float, optional
        Nominal rate; :meth:`update` uses ``1/rate_hz`` unless given ``dt_s``.
    frame, variant, **params
        Each sensor's observer, as for :class:`coahrs.Observer`.
    """

    def __init__(self, parents, joints, rate_hz=None, *, frame="NED", variant="extended", **params):
        self._parents, self._joints = _chain_layout(parents, joints, len(list(parents)))
        self._dt = None if rate_hz is None else 1.0 / positive("rate_hz", rate_hz)
        self._core = core.Chain(self._parents, core_params(frame, variant, **params), self._joints)
        s = len(self._parents)
        self.quat = np.tile([1.0, 0.0, 0.0, 0.0], (s, 1))
        self.delta_rad = np.zeros(s)
        self.residual_deg = np.zeros(s)
        self.joint_flags = np.zeros(s, dtype=np.uint32)

    def process(self, gyr, acc, mag=None, *, dt_s=None) -> ChainEstimate:
        """A block of steps, continuing from the current state: ``gyr``, ``acc`` (and ``mag``)
        shaped ``(N, S, 3)``; ``dt_s`` a scalar or ``(N,)`` (default ``1/rate_hz``)."""
        g = np.ascontiguousarray(gyr, dtype=np.float64)
        n = g.shape[0] if g.ndim == 3 else 0
        dt = self._dt if dt_s is None else dt_s
        if dt is None:
            raise ValueError("give dt_s (or rate_hz when making the ChainObserver)")
        dt = np.ascontiguousarray(np.broadcast_to(np.asarray(dt, dtype=np.float64), (n,)))
        q, d, jf, sf, r, sg = self._core.update_batch(g, np.ascontiguousarray(acc, dtype=np.float64),
                                                      None if mag is None else np.ascontiguousarray(mag, dtype=np.float64),
                                                      dt)
        if n:
            self.quat, self.delta_rad, self.residual_deg, self.joint_flags = q[-1], d[-1], np.rad2deg(r[-1]), jf[-1]
        axes, sigma = _joint_axes(self._core, self._parents)
        return ChainEstimate(q, d, np.rad2deg(r), jf, sf, np.rad2deg(sg), axes, sigma)

    @property
    def axes(self) -> list:
        """Each joint's axes now, as :attr:`ChainEstimate.axes` (None for roots and before an estimate)."""
        return _joint_axes(self._core, self._parents)[0]

    def set_joint_axes(self, sensor, parent_axis, child_axis, axis_angle_deg=90.0) -> None:
        """The axes of the joint to sensor ``sensor``'s parent (in the two sensors' axes), and a
        2-DoF joint's angle between them (deg; ignored for a hinge), from the next step on; δ is
        kept (``coahrs_chain_set_joint_axes``). A ValueError for a root, a ball joint, axes of
        zero length or not finite, or an angle outside [0, 180]."""
        self._core.set_joint_axes(int(sensor), _axis("parent_axis", parent_axis), _axis("child_axis", child_axis),
                                  float(np.deg2rad(axis_angle_deg)))

    def set_joint_delta(self, sensor, delta_rad, sigma_deg) -> None:
        """The heading offset δ (rad, in the chain's heading: the parent's δ plus the child's own
        heading's offset from the parent's) of the joint to sensor ``sensor``'s parent, acquired
        now with standard deviation ``sigma_deg`` (``coahrs_chain_set_joint_delta``): for an
        estimate from outside, such as a 2-DoF axes fit's heading offset."""
        self._core.set_joint_delta(int(sensor), float(delta_rad), float(np.deg2rad(sigma_deg)))

    def update(self, gyr, acc, mag=None, dt_s=None) -> np.ndarray:
        """One step: ``gyr``, ``acc`` (and ``mag``) shaped ``(S, 3)``; returns the ``(S, 4)``
        attitudes in the chain's heading."""
        self.process(np.asarray(gyr, dtype=np.float64)[None], np.asarray(acc, dtype=np.float64)[None],
                     None if mag is None else np.asarray(mag, dtype=np.float64)[None],
                     dt_s=None if dt_s is None else [dt_s])
        return self.quat.copy()

    @property
    def state(self) -> bytes:
        """The whole chain's state; assigning it back resumes bit for bit (same build)."""
        return self._core.get_state()[0]

    @state.setter
    def state(self, value) -> None:
        self._core.set_state(value)

    def reset(self) -> None:
        self._core.reset()


def estimate_chain(sensors, parents, joints, *, rate_hz=None, timestamps_s=None, frame="NED", variant="extended",
                   **params) -> ChainEstimate:
    """A tree of sensors, each through its joint to its parent, one time step for all (the C chain).

    Parameters
    ----------
    sensors : sequence of (gyr, acc, mag_or_None)
        ``(N, 3)`` arrays of one length on one time base; mag for all sensors or for none.
    parents : sequence of int
        Each sensor's parent index, −1 for a root; a parent comes before its children.
    joints : sequence of dict or None
        Each sensor's joint to its parent (:func:`joint_params`; None: a ball joint; ignored for roots).
    rate_hz, timestamps_s
        Exactly one.
    frame, variant, **params
        Each sensor's observer, as for :class:`coahrs.Observer` (``"extended"`` or ``"paper"``).
    """
    parents, jp = _chain_layout(parents, joints, len(sensors))
    gyr, acc, mag, dt = _chain_inputs(sensors, rate_hz=rate_hz, timestamps_s=timestamps_s)
    chain = core.Chain(parents, core_params(frame, variant, **params), jp)
    q, d, jf, sf, r, sg = chain.update_batch(gyr, acc, mag, dt)
    axes, sigma = _joint_axes(chain, parents)
    return ChainEstimate(q, d, np.rad2deg(r), jf, sf, np.rad2deg(sg), axes, sigma)


def _chain_inputs(sensors, *, rate_hz=None, timestamps_s=None):
    """``(gyr, acc, mag, dt)`` of a chain: the sensors' ``(gyr, acc, mag_or_None)`` stacked
    ``(N, S, 3)`` (mag None for a 6D chain) and the ``(N,)`` time steps of ``rate_hz`` or
    ``timestamps_s`` (exactly one)."""
    gyr = np.ascontiguousarray(np.stack([np.asarray(x[0], dtype=np.float64) for x in sensors], axis=1))
    acc = np.ascontiguousarray(np.stack([np.asarray(x[1], dtype=np.float64) for x in sensors], axis=1))
    mags = [x[2] if len(x) > 2 else None for x in sensors]
    if any(m is None for m in mags) and not all(m is None for m in mags):
        raise ValueError("give mag for every sensor of the chain or for none")
    mag = None if mags[0] is None else np.ascontiguousarray(np.stack([np.asarray(m, dtype=np.float64)
                                                                       for m in mags], axis=1))
    n = gyr.shape[0]
    if (rate_hz is None) == (timestamps_s is None):
        raise ValueError("give exactly one of rate_hz and timestamps_s")
    if rate_hz is not None:
        dt = np.full(n, 1.0 / positive("rate_hz", rate_hz))
    else:
        dt = time_steps(np.asarray(timestamps_s, dtype=np.float64))
    return gyr, acc, mag, np.ascontiguousarray(dt)


def _joint_axes(chain, parents):
    axes, sigma = [], np.full(len(parents), np.nan)
    for i, (p, a) in enumerate(zip(parents, chain.joint_axes())):
        known = p >= 0 and a["axes_known"]
        axes.append((np.array(a["parent_axis"]), np.array(a["child_axis"])) if known else None)
        if p >= 0 and a["estimate_axes"]:
            # the core's "no estimate yet" is the largest float, which degrees would overflow
            sigma[i] = np.rad2deg(a["sigma"]) if a["sigma"] < 1e300 else np.inf
    return axes, sigma
